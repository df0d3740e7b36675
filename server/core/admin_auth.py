"""The admin's credentials: the token's salted hash, login throttling, login sessions and CSRF.

- The database keeps the admin token as scrypt(sha256(token), random salt) only. A token this
  process has verified once is remembered as an HMAC under a key that lives in memory only, so a
  script's bearer calls cost one scrypt per process, not one per request.
- A token this process does not know yet costs an scrypt; those attempts are throttled per client
  address and for the whole server (429 + Retry-After), which also bounds the CPU they can take.
  The throttle is counted in the database (`server.core.quotas`), so it holds as configured
  however many workers serve: an attempt is rare traffic, and a write is cheap beside its scrypt.
- A login makes a random session id: the browser's cookie holds it, the database only its
  SHA-256 with its times. Sessions end after `admin_session_idle_s` without use and
  `admin_session_max_s` after login, and at logout. Nothing in the database makes a cookie.
- Cookie-authenticated state changes need the session's CSRF token (an HMAC keyed by the session
  id, so the database cannot give it either) and a same-origin `Origin` or `Sec-Fetch-Site`.
"""

from __future__ import annotations

import base64
import hashlib
import hmac
import logging
import secrets
import threading
import time

from sqlalchemy import delete, or_

from server.core import models
from server.core.errors import RateLimited
from server.core.quotas import SharedBuckets

log = logging.getLogger("vsearch.server")

MIN_TOKEN_LENGTH = 24
SCRYPT_N, SCRYPT_R, SCRYPT_P = 2**14, 8, 1  # about 16 MB and some 50 ms per hash
ADMIN_COOKIE = "vsearch_admin"
CSRF_FIELD = "csrf_token"
CSRF_HEADER = "x-csrf-token"
SAFE_METHODS = frozenset({"GET", "HEAD", "OPTIONS"})
SEEN_EVERY_S = 60.0  # a session's last use is written at most this often (one write, not one per request)


def _b64(raw: bytes) -> str:
    return base64.urlsafe_b64encode(raw).decode().rstrip("=")


def _unb64(text: str) -> bytes:
    return base64.urlsafe_b64decode(text + "=" * (-len(text) % 4))


def _prehash(token: str) -> bytes:
    # the KDF's input is the token's SHA-256, so that the unsalted hashes older databases kept
    # could be wrapped by the migration (0005) without knowing the token
    return hashlib.sha256(token.strip().encode()).digest()


def kdf(digest: bytes, salt: bytes, n: int = SCRYPT_N, r: int = SCRYPT_R, p: int = SCRYPT_P) -> bytes:
    return hashlib.scrypt(digest, salt=salt, n=n, r=r, p=p, maxmem=256 * r * n, dklen=32)


def hash_token(token: str) -> str:
    """What the database keeps of the admin token: `scrypt$N$r$p$salt$key`."""
    salt = secrets.token_bytes(16)
    return f"scrypt${SCRYPT_N}${SCRYPT_R}${SCRYPT_P}${_b64(salt)}${_b64(kdf(_prehash(token), salt))}"


def token_matches(stored: str, token: str) -> bool:
    """Whether `token` is the one `stored` (hash_token's string) was made from."""
    try:
        scheme, n, r, p, salt, key = stored.split("$")
        if scheme != "scrypt":
            return False
        expected = _unb64(key)
        return hmac.compare_digest(kdf(_prehash(token), _unb64(salt), int(n), int(r), int(p)), expected)
    except (ValueError, TypeError):  # not one of our strings: nothing matches it
        return False


def short_token_error(token: str | None) -> str | None:
    """Why a user-set admin token is refused at start, or None."""
    if token and len(token.strip()) < MIN_TOKEN_LENGTH:
        return (f"VSEARCH_ADMIN_TOKEN is {len(token.strip())} characters; it must be at least {MIN_TOKEN_LENGTH} "
                "(for one: python -c 'import secrets; print(secrets.token_urlsafe(32))')")
    return None


class AdminAuth:
    """The admin token check of one worker process, with its throttle and the login sessions."""

    def __init__(self, db, stored_hash: str, token: str | None, settings):
        self.db = db
        self.stored_hash = stored_hash
        self._key = secrets.token_bytes(32)  # memory only: what it remembers means nothing elsewhere
        self._known: list[bytes] = []
        self._lock = threading.Lock()
        if token:
            self._known.append(self._mac(token))
        self.per_client = SharedBuckets(db, "admin-logins", settings.admin_logins_per_client_per_minute, period=60.0)
        self.server_wide = SharedBuckets(db, "admin-logins-all", settings.admin_logins_per_minute, period=60.0)
        self.idle_s = float(settings.admin_session_idle_s)
        self.max_s = float(settings.admin_session_max_s)

    # --- the token -----------------------------------------------------------------------------------------

    def _mac(self, token: str) -> bytes:
        return hmac.new(self._key, token.strip().encode(), hashlib.sha256).digest()

    def known(self, token: str | None) -> bool:
        """Whether this process has verified `token` before: cheap, no scrypt, never throttled."""
        if not token or not token.strip():
            return False
        mac = self._mac(token)
        return any(hmac.compare_digest(mac, k) for k in list(self._known))

    def verify(self, token: str | None, client: str) -> bool:
        """Whether `token` is the admin token; raises RateLimited (429) when this client or the
        server has tried too many unknown tokens lately."""
        if not token or not token.strip():
            return False
        if self.known(token):
            return True
        for buckets, key, who in ((self.per_client, client, "from this address"),
                                  (self.server_wide, "*", "on this server")):
            wait = buckets.take(key)
            if wait is not None:
                log.warning("refused an admin token attempt from %s: too many attempts %s (retry in %.0f s)",
                            client, who, wait)
                raise RateLimited(f"too many admin token attempts {who}: at most {buckets.rate:g} a minute; "
                                  f"retry in {max(1, round(wait))} s", wait)
        if token_matches(self.stored_hash, token):
            with self._lock:
                self._known = [*self._known[-3:], self._mac(token)]
            return True
        log.warning("wrong admin token from %s", client)
        return False

    def bearer(self, authorization: str | None, client: str) -> bool:
        scheme, _, token = (authorization or "").partition(" ")
        return scheme.lower() == "bearer" and self.verify(token, client)

    def bearer_known(self, authorization: str | None) -> bool:
        scheme, _, token = (authorization or "").partition(" ")
        return scheme.lower() == "bearer" and self.known(token)

    # --- sessions ------------------------------------------------------------------------------------------

    @staticmethod
    def session_key(session_id: str) -> str:
        return hashlib.sha256(session_id.encode()).hexdigest()

    def login(self, client: str) -> str:
        """A new session; its id goes into the cookie and nowhere else."""
        session_id = secrets.token_urlsafe(32)
        now = time.time()
        with self.db.session() as s, self.db.transaction(s):
            s.execute(delete(models.AdminSession).where(or_(models.AdminSession.seen < now - self.idle_s,
                                                            models.AdminSession.created < now - self.max_s)))
            s.add(models.AdminSession(key=self.session_key(session_id), created=now, seen=now, client=client[:64]))
        log.info("admin login from %s", client)
        return session_id

    def session_alive(self, session_id: str | None) -> bool:
        """Whether a cookie's session exists and has expired neither way; its use is recorded."""
        if not session_id or len(session_id) > 128:
            return False
        key = self.session_key(session_id)
        now = time.time()
        with self.db.session() as s:
            row = s.get(models.AdminSession, key)
            if row is None:
                return False
            if now - row.seen > self.idle_s or now - row.created > self.max_s:
                with self.db.transaction(s):
                    s.execute(delete(models.AdminSession).where(models.AdminSession.key == key))
                return False
            # written often enough that an idle session ends no sooner than 3/4 of idle_s after its last use
            if now - row.seen > min(SEEN_EVERY_S, self.idle_s / 4):
                with self.db.transaction(s):
                    row.seen = now
        return True

    def logout(self, session_id: str | None) -> None:
        if not session_id:
            return
        with self.db.session() as s, self.db.transaction(s):
            s.execute(delete(models.AdminSession).where(models.AdminSession.key == self.session_key(session_id)))


def revoke_all_sessions(db) -> None:
    """End every admin login (a new admin token makes the old logins worthless)."""
    with db.session() as s, db.transaction(s):
        s.execute(delete(models.AdminSession))


def csrf_token(session_id: str) -> str:
    """The CSRF token of a session: derived from its id, which only the browser holds."""
    return hmac.new(session_id.encode(), b"vsearch-admin-csrf", hashlib.sha256).hexdigest()
