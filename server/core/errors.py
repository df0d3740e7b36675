"""Domain errors: what the services refuse, in their own words. `create_app` maps each to its HTTP
status, so the code under the routers never speaks HTTP (the FastAPI template's shape)."""

from __future__ import annotations


class DomainError(Exception):
    """A refusal whose message says what to do; `status` is the HTTP answer it becomes."""

    status = 400

    @property
    def detail(self) -> str:
        return str(self)


class NotFound(DomainError):
    status = 404


class Conflict(DomainError):
    """The request does not fit the current state (a stale seq, an episode that is over)."""

    status = 409


class Invalid(DomainError):
    """The request is well formed but asks for something this server does not allow."""

    status = 422
