"""Domain errors: what the services refuse, in their own words. `create_app` maps each to its HTTP
status, so the code under the routers never speaks HTTP (the FastAPI template's shape)."""

from __future__ import annotations

import math


class DomainError(Exception):
    """A refusal whose message says what to do; `status` is the HTTP answer it becomes."""

    status = 400

    @property
    def detail(self) -> str:
        return str(self)


class Unauthorized(DomainError):
    """No credential, or one nobody holds (a participant token that was never issued)."""

    status = 401


class NotFound(DomainError):
    status = 404


class Conflict(DomainError):
    """The request does not fit the current state (a stale seq, an episode that is over)."""

    status = 409


class Invalid(DomainError):
    """The request is well formed but asks for something this server does not allow."""

    status = 422


class Refused(Exception):
    """A quota (429) or capacity (503) refusal, answered as JSON with Retry-After in seconds (api/main.py)."""

    def __init__(self, status: int, detail: str, retry_after: float | None):
        super().__init__(detail)
        self.status = status
        self.detail = detail
        self.retry_after = None if retry_after is None else max(1, math.ceil(retry_after))


class RateLimited(Refused):
    def __init__(self, detail: str, retry_after: float | None):
        super().__init__(429, detail, retry_after)


class Busy(Refused):
    def __init__(self, detail: str, retry_after: float = 2.0):
        super().__init__(503, detail, retry_after)
