"""Security headers on every response: the pages' Content-Security-Policy, no framing, no MIME
sniffing, no Referer (play URLs carry panel ids), and no caching of API and admin answers.

The policy allows the app's own origin only: no inline script or style (the pages load theirs
from /static), images also from data: and blob: URLs the pages make themselves. The Swagger UI
page (/docs) starts with one inline script of FastAPI's that holds no request data; its hash is
added to that page's policy. ReDoc (/redoc) writes its styles at run time and runs a worker
from a blob: URL, so its page alone also allows inline styles and blob: workers.
"""

from __future__ import annotations

import base64
import hashlib
import re

POLICY = {
    "default-src": "'self'",
    "script-src": "'self'",
    "style-src": "'self'",
    "img-src": "'self' data: blob:",
    "font-src": "'self'",
    "connect-src": "'self'",
    "worker-src": "'self'",
    "object-src": "'none'",
    "base-uri": "'none'",
    "form-action": "'self'",
    "frame-ancestors": "'none'",
}
INLINE_SCRIPT = re.compile(rb"<script>(.*?)</script>", re.S)  # FastAPI's docs pages: no attributes


def policy(**changes: str) -> str:
    return "; ".join(f"{k} {changes.get(k.replace('-', '_'), v)}" for k, v in POLICY.items())


PAGE_POLICY = policy().encode()
REDOC_POLICY = policy(style_src="'self' 'unsafe-inline'", worker_src="'self' blob:").encode()
ALWAYS = [(b"x-content-type-options", b"nosniff"), (b"referrer-policy", b"no-referrer"),
          (b"x-frame-options", b"DENY")]
NO_STORE_PREFIXES = ("/api/", "/admin")


class SecurityHeaders:
    """Pure ASGI middleware (outermost, so refusals by the limits carry the headers too)."""

    def __init__(self, app, docs_paths: tuple[str, ...] = ("/docs", "/docs/oauth2-redirect"),
                 redoc_path: str | None = "/redoc"):
        self.app = app
        self.docs_paths = frozenset(p for p in docs_paths if p)
        self.redoc_path = redoc_path

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        path = scope["path"]
        if path in self.docs_paths:
            return await self._hashed(scope, receive, send)
        csp = REDOC_POLICY if path == self.redoc_path else PAGE_POLICY
        no_store = path.startswith(NO_STORE_PREFIXES)

        async def with_headers(message):
            if message["type"] == "http.response.start":
                _add(message, csp, no_store)
            await send(message)

        await self.app(scope, receive, with_headers)

    async def _hashed(self, scope, receive, send):
        """A docs page, held back until its inline scripts are hashed into its policy."""
        start, body = None, []

        async def hold(message):
            nonlocal start
            if message["type"] == "http.response.start":
                start = message
            elif message["type"] == "http.response.body":
                body.append(message.get("body", b""))
                if not message.get("more_body", False):
                    hashes = " ".join(f"'sha256-{base64.b64encode(hashlib.sha256(s).digest()).decode()}'"
                                      for s in INLINE_SCRIPT.findall(b"".join(body)))
                    _add(start, policy(script_src=f"'self' {hashes}".strip()).encode(), False)
                    await send(start)
                    await send({"type": "http.response.body", "body": b"".join(body)})
            else:
                await send(message)

        await self.app(scope, receive, hold)


def _add(message, csp: bytes, no_store: bool) -> None:
    """The headers the app did not set itself, on a response's start message (raw bytes: this runs on
    every key press; starlette's MutableHeaders took twice as long)."""
    headers = message.get("headers", [])
    if not isinstance(headers, list):
        headers = list(headers)
    message["headers"] = headers
    present = {name.lower() for name, _ in headers}
    headers += [(name, value) for name, value in ALWAYS if name not in present]
    if b"content-security-policy" not in present:
        headers.append((b"content-security-policy", csp))
    if no_store and b"cache-control" not in present:
        headers.append((b"cache-control", b"no-store"))
