"""Token buckets that every worker of one server shares through a memory-mapped file.

For the per-request rate limit: it is spent on every request, so a database write each time
(`server.core.quotas`, right for rare quotas) would cost more than the request. Here a spend is a
lock, two float reads and two float writes on a file all workers map, a few microseconds.

The file (`<data dir>/request-rate.v1.buckets`, owner-only) is a 64-byte header (magic, slot
count, a random salt) and then `slots` slots of (tokens, stamp) as float64. A client key goes
to the slot its salted BLAKE2b hash names, so two keys that land in one slot share a bucket:
with 65,536 slots and 1,000 busy addresses, about 1.5 % of them share theirs with another. The
salt is new with each file, so nobody can aim an address at someone else's slot.

Each spend holds a `flock` on the file (not an fcntl record lock: closing any other descriptor
of a file drops those, see server.core.dblocks) and a thread lock (flock is held per open file,
so threads of one process would not exclude each other). Stamps are wall-clock time, since the
file is shared by processes and outlives them: a slot never written (stamp 0) or idle for a
whole period is full, and a stamp ahead of now (the clock stepped back) refills nothing that once.
The file is only ever created or grown, never shrunk, so no worker's mapping can lose its pages.
"""

from __future__ import annotations

import hashlib
import logging
import mmap
import os
import secrets
import struct
import threading
import time
import weakref
from pathlib import Path

from server.core.limits import Buckets, Checked

try:
    import fcntl
except ImportError:  # not on POSIX: each worker counts for itself (limits.Buckets)
    fcntl = None

log = logging.getLogger("vsearch.server")

MAGIC = b"vsbucket"
HEADER = struct.Struct("<8sI16s")  # magic, slots, salt; padded to HEADER_BYTES
HEADER_BYTES = 64
SLOT = struct.Struct("<dd")  # tokens, stamp (time.time())
SLOTS = 1 << 16  # 1 MiB of slots
OFFSETS_KEPT = 20_000  # clients whose slot a process remembers (all forgotten at once beyond)


def bucket_file(data_dir: Path) -> Path:
    """Where a server's workers share their per-request buckets (the layout's version is in the name)."""
    return Path(data_dir) / "request-rate.v1.buckets"


class FileBuckets(Checked):
    """`rate` events per `period` seconds per key, in bursts of up to `rate`, counted in a file that
    every process opening the same path shares. The interface of `limits.Buckets` (take / check)."""

    def __init__(self, path: Path, rate: int, period: float = 60.0, slots: int = SLOTS):
        self.path = Path(path)
        self.rate = max(1, int(rate))
        self.period = float(period)
        self.slots = int(slots)
        self._per_s = self.rate / self.period
        self._lock = threading.Lock()
        self._offsets: dict[str, int] = {}  # key -> its slot's offset: the salted hash is a fifth of a take
        self._fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o600)
        try:
            self._salt = self._open_layout()
            self._map = mmap.mmap(self._fd, HEADER_BYTES + self.slots * SLOT.size)
        except BaseException:
            os.close(self._fd)
            raise
        # an app dropped without shutting down (tests make many) must not leak its descriptor
        self._closer = weakref.finalize(self, _close, self._map, self._fd)

    def _open_layout(self) -> bytes:
        """The file's salt, writing a header (and growing the file) first where no process has yet."""
        size = HEADER_BYTES + self.slots * SLOT.size
        fcntl.flock(self._fd, fcntl.LOCK_EX)
        try:
            magic, slots, salt = HEADER.unpack(os.pread(self._fd, HEADER.size, 0).ljust(HEADER.size, b"\0"))
            if magic == MAGIC and slots == self.slots and os.fstat(self._fd).st_size >= size:
                return salt
            # new, or left half-made by a process that died making it: every slot starts empty (full)
            if magic == MAGIC and slots != self.slots:
                log.warning("%s had %d slots, not %d: starting it afresh", self.path, slots, self.slots)
            salt = secrets.token_bytes(16)
            os.ftruncate(self._fd, max(size, os.fstat(self._fd).st_size))
            os.pwrite(self._fd, b"\0" * (self.slots * SLOT.size), HEADER_BYTES)
            os.pwrite(self._fd, HEADER.pack(MAGIC, self.slots, salt), 0)
            return salt
        finally:
            fcntl.flock(self._fd, fcntl.LOCK_UN)

    def slot(self, key: str) -> int:
        """The slot that holds `key`'s bucket (shared with any other key that hashes there)."""
        digest = hashlib.blake2b(key.encode(), digest_size=8, key=self._salt).digest()
        return int.from_bytes(digest, "little") % self.slots

    def take(self, key: str, n: int = 1) -> float | None:
        """Spend n tokens of `key`: None if allowed, else the seconds until they would be."""
        offset = self._offsets.get(key)
        if offset is None:
            if len(self._offsets) >= OFFSETS_KEPT:
                self._offsets.clear()
            offset = self._offsets[key] = HEADER_BYTES + self.slot(key) * SLOT.size
        with self._lock:
            fcntl.flock(self._fd, fcntl.LOCK_EX)
            try:
                now = time.time()
                tokens, stamp = SLOT.unpack_from(self._map, offset)
                tokens = min(float(self.rate), tokens + max(0.0, now - stamp) * self._per_s)
                wait = None
                if tokens >= n:
                    tokens -= n
                else:
                    wait = (n - tokens) / self._per_s
                SLOT.pack_into(self._map, offset, tokens, now)
            finally:
                fcntl.flock(self._fd, fcntl.LOCK_UN)
        return wait

    def close(self) -> None:
        with self._lock:
            self._closer()


def _close(mapping: mmap.mmap, fd: int) -> None:
    mapping.close()
    os.close(fd)


def shared_buckets(path: Path, rate: int, period: float, max_keys: int = 20_000) -> FileBuckets | Buckets:
    """Buckets all workers share through `path`; where the file cannot be made (or there is no flock),
    this process's own, with a warning: a limit is a bound on abuse, never a reason to refuse everyone."""
    if fcntl is not None:
        try:
            return FileBuckets(path, rate, period)
        except OSError as err:
            log.warning("the request rate limit is counted per worker: %s could not be shared (%s)", path, err)
    return Buckets(rate, period, max_keys=max_keys)
