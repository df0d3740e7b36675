"""Log hygiene: no participant token and no panel id in the access log, one line per burst of refusals."""

from __future__ import annotations

import logging
import re
import threading
import time
from urllib.parse import unquote_plus

# query parameters whose values never reach the log: participant tokens, and what a study link
# carries from the recruitment panel (the person's id, and the session id that resumes them)
SECRET_PARAMS = frozenset({
    "token", "access_token",
    "pid", "prolific_pid", "session_id", "study_id",  # ours and Prolific's
    "workerid", "assignmentid", "hitid",  # MTurk's
})
_QUERY = re.compile(r"\?([^\s\"#]*)")
_SEPARATOR = re.compile(r"([&;])")


def _scrub(query: str) -> str:
    out = []
    for part in _SEPARATOR.split(query):
        key, eq, _ = part.partition("=")
        # keys compared decoded and case-blind: %50ROLIFIC_PID and prolific_pid are PROLIFIC_PID too
        if eq and unquote_plus(key).strip().lower() in SECRET_PARAMS:
            part = f"{key}=[redacted]"
        out.append(part)
    return "".join(out)


def redact(text: str) -> str:
    """`text` (a path with its query string, a bare query string, or a log line) with the value of
    every secret query parameter (`token=`, `PROLIFIC_PID=`, `SESSION_ID=`, ...) replaced by `[redacted]`."""
    if "?" not in text:
        return _scrub(text) if "=" in text and not any(c.isspace() for c in text) else text
    return _QUERY.sub(lambda m: "?" + _scrub(m.group(1)), text)


class RedactTokens(logging.Filter):
    """For uvicorn's access log, whose record args are (client, method, path?query, http version, status)."""

    def filter(self, record: logging.LogRecord) -> bool:
        if isinstance(record.args, tuple):
            record.args = tuple(redact(a) if isinstance(a, str) and "=" in a else a for a in record.args)
        elif isinstance(record.msg, str) and "=" in record.msg:
            record.msg = redact(record.msg)
        return True


# messages that come once per refused connection or request: the first of a burst is logged, then
# a count every `window` seconds while the burst lasts, never a traceback per connection
BURSTY = (
    "Exceeded concurrency limit",
    "Exceeded the request rate of a client",
    "socket.accept() out of system resource",
    "Invalid HTTP request received",
    "closed an idle connection",
)


class BurstFilter(logging.Filter):
    def __init__(self, window: float = 10.0):
        super().__init__()
        self.window = window
        self._seen: dict[str, tuple[float, int]] = {}
        self._lock = threading.Lock()

    def filter(self, record: logging.LogRecord) -> bool:
        try:
            message = record.getMessage()
        except Exception:
            return True
        key = next((b for b in BURSTY if b in message), None)
        if key is None:
            return True
        now = time.monotonic()
        with self._lock:
            start, suppressed = self._seen.get(key, (None, 0))
            if start is not None and now - start < self.window:
                self._seen[key] = (start, suppressed + 1)
                return False
            self._seen[key] = (now, 0)
        record.exc_info = None
        record.exc_text = None
        record.msg = (f"{key} (and {suppressed} more like it in the last {self.window:.0f} s)" if suppressed
                      else f"{key} (repeats are counted, one line per {self.window:.0f} s)")
        record.args = ()
        return True


_installed = False


def install() -> None:
    """Add the filters to uvicorn's and asyncio's loggers (once per process)."""
    global _installed
    if _installed:
        return
    _installed = True
    logging.getLogger("uvicorn.access").addFilter(RedactTokens())
    burst = BurstFilter()
    for name in ("uvicorn.error", "asyncio", "vsearch.server"):
        logging.getLogger(name).addFilter(burst)
