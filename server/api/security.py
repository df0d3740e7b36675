"""What a request proves: who asks (its address), whether it is the admin (bearer token or a live
login cookie), and whether a cookie-authenticated change comes from this server's own pages (CSRF).

The credentials themselves (the token's hash, login sessions, throttling) are `server.core.admin_auth`.
"""

from __future__ import annotations

import hmac
import logging

from fastapi import Request

from server.core.admin_auth import ADMIN_COOKIE, AdminAuth, csrf_token

log = logging.getLogger("vsearch.server")

_VIA = "vsearch.admin_via"  # where a request's authentication is kept once worked out


def client_key(request: Request) -> str:
    """Who is asking: the client address (behind a proxy, uvicorn's --forwarded-allow-ips sets it)."""
    return request.client.host if request.client else "unknown"


def admin_via(request: Request) -> str | None:
    """How a request proves it is the admin: "bearer", "cookie" (a live login session) or None.

    Worked out once per request; a throttled token attempt raises RateLimited.
    """
    if _VIA in request.scope:
        return request.scope[_VIA]
    auth: AdminAuth = request.app.state.admin_auth
    via = None
    if auth.bearer(request.headers.get("authorization"), client_key(request)):
        via = "bearer"
    elif auth.session_alive(request.cookies.get(ADMIN_COOKIE)):
        via = "cookie"
    request.scope[_VIA] = via
    return via


def own_origin(request: Request) -> str:
    forwarded = request.headers.get("x-forwarded-proto", "").split(",")[0].strip().lower()
    scheme = forwarded or request.url.scheme
    return f"{scheme}://{request.headers.get('host', '')}".lower()


def same_origin(request: Request) -> bool:
    """Whether the browser says the request comes from this server's own pages.

    A page on another port of the same host is the same *site* (SameSite cookies go with it)
    but another *origin*, and is refused here.
    """
    site = request.headers.get("sec-fetch-site")
    if site is not None:
        return site == "same-origin"
    origin = request.headers.get("origin")
    return bool(origin) and origin.lower() == own_origin(request)


def csrf_ok(request: Request, supplied: str | None) -> bool:
    """A cookie-authenticated state change: the session's CSRF token and a same-origin request."""
    session_id = request.cookies.get(ADMIN_COOKIE) or ""
    token_right = bool(supplied) and hmac.compare_digest(str(supplied).encode(), csrf_token(session_id).encode())
    origin_right = same_origin(request)
    if not (token_right and origin_right):
        why = ("missing or wrong CSRF token" if origin_right else
               f"not from this server's pages (Origin {request.headers.get('origin')!r}, "
               f"Sec-Fetch-Site {request.headers.get('sec-fetch-site')!r})")
        log.warning("refused a cookie-authenticated %s %s from %s: %s", request.method, request.url.path,
                    client_key(request), why)
        return False
    return True
