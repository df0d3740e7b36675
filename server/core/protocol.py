"""uvicorn's h11 protocol with a deadline for request heads and a cap on connections that never sent one.

uvicorn closes a keep-alive connection that stays idle after a response, but a new
connection that never sends a complete request head is kept open for ever (its
keep-alive timer is cancelled by any byte received). Here:

- every connection must deliver a complete request head within `header_timeout`
  seconds (default 10) of opening or of its previous response; otherwise it is closed;
- at most `max_pending` connections (default 4096) per worker may be open without
  having sent a first complete request head; a new one beyond that closes the oldest
  of them. Idle and slowloris connections are shed this way, while the connections of
  real clients, which have sent requests, are never counted or closed for it (a limit
  on all connections, like uvicorn's own --limit-concurrency, would refuse the players
  once an attacker held the slots; `vsearch serve --limit-concurrency` counts requests
  in progress instead, see server/api/main.py).

The two limits travel on `ServeConfig`, uvicorn's Config with two more fields: uvicorn
pickles its Config into each worker process, so every worker gets them as the parent set
them, with no environment variables in between.
"""

from __future__ import annotations

import logging

import uvicorn
from uvicorn.protocols.http.h11_impl import H11Protocol

log = logging.getLogger("uvicorn.error")

HEADER_TIMEOUT = 10.0
MAX_PENDING = 4096


class ServeConfig(uvicorn.Config):
    """uvicorn's Config plus the request-head deadline and the cap on connections without a request."""

    def __init__(self, *args, header_timeout: float = HEADER_TIMEOUT, max_pending: int = MAX_PENDING, **kwargs):
        super().__init__(*args, **kwargs)
        self.header_timeout = max(0.5, float(header_timeout))
        self.max_pending = max(1, int(max_pending))


class HeaderDeadlineH11Protocol(H11Protocol):
    _pending: dict[HeaderDeadlineH11Protocol, None] = {}  # per process: one event loop per worker

    def __init__(self, config, *args, **kwargs) -> None:
        super().__init__(config, *args, **kwargs)
        self.header_timeout = getattr(config, "header_timeout", HEADER_TIMEOUT)
        self.max_pending = getattr(config, "max_pending", MAX_PENDING)

    def connection_made(self, transport) -> None:  # type: ignore[override]
        super().connection_made(transport)
        self._header_task = None
        self._arm()
        pending = HeaderDeadlineH11Protocol._pending
        pending[self] = None
        while len(pending) > self.max_pending:
            oldest = next(iter(pending))
            pending.pop(oldest, None)
            if oldest is not self and not oldest.transport.is_closing():
                log.info("closed an idle connection: more than %d connections without a request", self.max_pending)
                oldest.transport.close()

    def _arm(self) -> None:
        self._disarm()
        self._header_task = self.loop.call_later(self.header_timeout, self._header_deadline)

    def _disarm(self) -> None:
        task = getattr(self, "_header_task", None)
        if task is not None:
            task.cancel()
            self._header_task = None

    def _header_deadline(self) -> None:
        self._header_task = None
        waiting = self.cycle is None or self.cycle.response_complete
        if waiting and not self.transport.is_closing():
            log.info("closed an idle connection: no complete request head within %.0f s", self.header_timeout)
            self.transport.close()

    def handle_events(self) -> None:
        super().handle_events()
        if self.cycle is not None and not self.cycle.response_complete:
            self._disarm()  # a request head arrived; its body and response have their own limits
            HeaderDeadlineH11Protocol._pending.pop(self, None)

    def on_response_complete(self) -> None:
        super().on_response_complete()
        if not self.transport.is_closing():
            self._arm()

    def connection_lost(self, exc) -> None:
        self._disarm()
        HeaderDeadlineH11Protocol._pending.pop(self, None)
        super().connection_lost(exc)
