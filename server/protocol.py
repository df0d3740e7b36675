"""uvicorn's h11 protocol with a deadline for request headers (slowloris and idle connections).

uvicorn closes a keep-alive connection that stays idle after a response, but a new
connection that never sends a complete request head is kept open for ever (its
keep-alive timer is cancelled by any byte received). Here every connection must
deliver a complete request head within `VSEARCH_HEADER_TIMEOUT` seconds (default 10)
of opening or of its previous response; otherwise it is closed.
"""

from __future__ import annotations

import logging
import os

from uvicorn.protocols.http.h11_impl import H11Protocol

log = logging.getLogger("uvicorn.error")


def header_timeout() -> float:
    try:
        return max(0.5, float(os.environ.get("VSEARCH_HEADER_TIMEOUT", "10")))
    except ValueError:
        return 10.0


class HeaderDeadlineH11Protocol(H11Protocol):
    header_timeout = header_timeout()

    def connection_made(self, transport) -> None:  # type: ignore[override]
        super().connection_made(transport)
        self._header_task = None
        self._arm()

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

    def on_response_complete(self) -> None:
        super().on_response_complete()
        if not self.transport.is_closing():
            self._arm()

    def connection_lost(self, exc) -> None:
        self._disarm()
        super().connection_lost(exc)
