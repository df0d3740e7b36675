"""Helpers for tests and benchmarks: a real uvicorn server process on a free port."""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import httpx

REPO = Path(__file__).resolve().parents[1]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class ServerProcess:
    """`vsearch serve` in a subprocess on `db_url`; start() waits for /api/health."""

    def __init__(self, db_url: str, *, admin_token: str | None = "test-admin-token-for-the-test-suite", port: int | None = None,
                 log_path: Path | None = None, extra_env: dict[str, str] | None = None, workers: int = 1,
                 extra_args: list[str] | None = None, access_log: bool = False, log_level: str = "warning"):
        self.db_url = db_url
        self.admin_token = admin_token
        self.port = port or free_port()
        self.log_path = log_path
        self.extra_env = extra_env or {}
        self.workers = workers
        self.extra_args = list(extra_args or [])
        self.access_log = access_log
        self.log_level = log_level
        self.proc: subprocess.Popen | None = None
        self._log = None

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}"

    def start(self, timeout: float = 60.0) -> ServerProcess:
        env = dict(os.environ, **self.extra_env)
        env.pop("VSEARCH_ADMIN_TOKEN", None)
        if self.admin_token is not None:  # None: the server generates one (and prints it once)
            env["VSEARCH_ADMIN_TOKEN"] = self.admin_token
        env["PYTHONPATH"] = str(REPO) + os.pathsep + env.get("PYTHONPATH", "")
        cmd = [sys.executable, "-m", "server",
               "serve", "--port", str(self.port), "--db", self.db_url, "--log-level", self.log_level,
               "--workers", str(self.workers), *([] if self.access_log else ["--no-access-log"]), *self.extra_args]
        self._log = open(self.log_path, "ab") if self.log_path else subprocess.DEVNULL
        self.proc = subprocess.Popen(cmd, cwd=REPO, env=env, stdout=self._log, stderr=self._log)
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise RuntimeError(f"the server exited with status {self.proc.returncode}; see {self.log_path}")
            try:
                if httpx.get(self.url + "/api/health", timeout=1.0).status_code == 200:
                    return self
            except httpx.HTTPError:
                pass
            time.sleep(0.1)
        self.stop()
        raise RuntimeError(f"the server did not answer /api/health within {timeout:.0f}s")

    @property
    def pid(self) -> int | None:
        return None if self.proc is None else self.proc.pid

    def kill(self) -> None:
        """SIGKILL: no shutdown handlers run, as after a crash or `kill -9`.

        The worker and agent processes go too: orphaned, they would go on serving and writing.
        """
        if self.proc is not None and self.proc.poll() is None:
            descendants = _descendants(self.proc.pid)
            self.proc.send_signal(signal.SIGKILL)
            self.proc.wait(10)
            for pid in descendants:
                with contextlib.suppress(ProcessLookupError):
                    os.kill(pid, signal.SIGKILL)
            deadline = time.monotonic() + 10
            while any(_alive(pid) for pid in descendants) and time.monotonic() < deadline:
                time.sleep(0.02)

    def stop(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(10)
            except subprocess.TimeoutExpired:
                self.kill()
        if self._log not in (None, subprocess.DEVNULL):
            self._log.close()
            self._log = None

    def __enter__(self) -> ServerProcess:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()


def _descendants(pid: int) -> list[int]:
    out, todo = [], [pid]
    while todo:
        children = child_pids(todo.pop())
        out += children
        todo += children
    return out


def _alive(pid: int) -> bool:
    """Running or stopped, not gone or a zombie (an orphan's zombie waits for init)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def rss_bytes(pid: int) -> int:
    """Resident memory of one process (Linux /proc)."""
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) * 1024
    return 0


def child_pids(pid: int) -> list[int]:
    """Direct children of a process, started by any of its threads (Linux /proc)."""
    out: set[int] = set()
    try:
        tasks = os.listdir(f"/proc/{pid}/task")
    except OSError:
        return []
    for task in tasks:
        try:
            with open(f"/proc/{pid}/task/{task}/children") as f:
                out.update(int(x) for x in f.read().split())
        except OSError:
            pass
    return sorted(out)


def connection_owners(port: int, pids: list[int]) -> dict[int, int]:
    """Client port -> the pid among `pids` that accepted its connection to `port` (Linux /proc: the
    accepted socket's inode in /proc/net/tcp, found among that process's descriptors)."""
    inode_pid = {}
    for pid in pids:
        with contextlib.suppress(OSError):
            for fd in os.listdir(f"/proc/{pid}/fd"):
                with contextlib.suppress(OSError):
                    link = os.readlink(f"/proc/{pid}/fd/{fd}")
                    if link.startswith("socket:["):
                        inode_pid[link[8:-1]] = pid
    owners = {}
    for line in Path("/proc/net/tcp").read_text().splitlines()[1:]:
        fields = line.split()
        local_port, remote_port = (int(address.split(":")[1], 16) for address in fields[1:3])
        if local_port == port and fields[9] in inode_pid:
            owners[remote_port] = inode_pid[fields[9]]
    return owners


def clients_on_each_worker(server: ServerProcess, per_worker: int, timeout: float = 180.0) -> list[httpx.Client]:
    """`per_worker` keep-alive clients on each worker of `vsearch serve --workers N`, so a test's requests
    reach all of them. Connections opened one after another on an idle server all go to the worker that
    wins the first, so they are opened in waves at once, until every worker holds its share (the last
    may still be starting when the first answers). Each connection's first request comes from an
    address of its own (10.255.x.y), so it spends no quota a test counts."""
    wave, clients, by_worker = 2 * per_worker, [], {}
    deadline = time.monotonic() + timeout

    def connect(numbered: tuple[int, httpx.Client], barrier: threading.Barrier) -> int:
        i, client = numbered
        barrier.wait()
        r = client.get("/api/health", headers={"X-Forwarded-For": f"10.255.{i // 250}.{i % 250 + 1}"})
        return r.extensions["network_stream"].get_extra_info("client_addr")[1]

    while True:
        new = [httpx.Client(base_url=server.url, timeout=60, follow_redirects=False) for _ in range(wave)]
        with ThreadPoolExecutor(wave) as pool:
            ports = list(pool.map(connect, enumerate(new, start=len(clients)), [threading.Barrier(wave)] * wave))
        clients += zip(ports, new)
        owners = connection_owners(server.port, child_pids(server.pid))
        by_worker = {}
        for port, client in clients:
            if port in owners:
                by_worker.setdefault(owners[port], []).append(client)
        if sum(len(mine) >= per_worker for mine in by_worker.values()) >= server.workers:
            break
        if time.monotonic() > deadline:
            for _, client in clients:
                client.close()
            raise RuntimeError(f"connections per worker {[len(m) for m in by_worker.values()]}, wanted "
                               f"{per_worker} on each of {server.workers}")
        time.sleep(0.5)
    kept = [client for mine in by_worker.values() if len(mine) >= per_worker for client in mine[:per_worker]]
    for _, client in clients:
        if client not in kept:
            client.close()
    return kept


def bomb_checkpoint(tensor_bytes: int, *, compressed: bool = True, chunk: int = 1 << 20) -> bytes:
    """A `.pt`-shaped zip whose one tensor record holds `tensor_bytes` zero bytes.

    Compressed (deflate), a few hundred MB of tensor make a file of well under 1 MB: the
    zip bomb a checkpoint upload must refuse before expanding it. Uncompressed, the file
    is as big as the tensor (for checking the tensor-size limit).
    """
    import io
    import pickle
    import zipfile
    from collections import OrderedDict

    class Storage:
        pass

    storage = Storage()

    class Tensor:
        def __reduce__(self):
            import torch._utils

            return (torch._utils._rebuild_tensor_v2, (storage, 0, (tensor_bytes // 4,), (1,), False, OrderedDict()))

    class Pickler(pickle.Pickler):
        def persistent_id(self, obj):
            if obj is storage:
                import torch

                return ("storage", torch.FloatStorage, "0", "cpu", tensor_bytes // 4)
            return None

    payload = {"format": "vsearch-agent", "version": 1, "kind": "temporal", "arch": {}, "env": "gaussian",
               "grid": [10, 10], "train_levels": None, "config": {}, "global_step": 0,
               "state_dict": {"encoder.weight": Tensor()}}
    buf = io.BytesIO()
    Pickler(buf, protocol=2).dump(payload)
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w", compression=zipfile.ZIP_STORED) as z:
        z.writestr("archive/data.pkl", buf.getvalue())
        z.writestr("archive/byteorder", "little")
        info = zipfile.ZipInfo("archive/data/0")
        info.compress_type = zipfile.ZIP_DEFLATED if compressed else zipfile.ZIP_STORED
        with z.open(info, "w", force_zip64=True) as f:
            zeros = bytes(chunk)
            left = tensor_bytes
            while left > 0:
                f.write(zeros[:min(chunk, left)])
                left -= chunk
    return out.getvalue()


def agent_episode(client, body: dict, *, timeout: float = 120.0) -> dict:
    """POST /api/episodes with an agent and return the finished episode: at once (201), or by polling
    the play a 202 answer gives until it is done. `client` is an httpx or TestClient client."""
    r = client.post("/api/episodes", json=body)
    if r.status_code == 201:
        return r.json()
    if r.status_code != 202:
        raise AssertionError(f"POST /api/episodes answered {r.status_code}: {r.text}")
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        play = client.get(r.json()["url"]).json()
        if play["status"] == "done":
            return play["episode"]
        if play["status"] == "failed":
            raise AssertionError(f"the agent play failed: {play['error']}")
        time.sleep(0.05)
    raise AssertionError(f"the agent play {r.json()['url']} did not finish within {timeout:.0f} s")
