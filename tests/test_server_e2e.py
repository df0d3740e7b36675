"""Against a real uvicorn process: the HTTP round trip, and a kill -9 restart that loses no step."""

from __future__ import annotations

import httpx
import numpy as np
import pytest

from server.core.live import rebuild
from server.testing import ServerProcess, agent_episode
from vsearch_core.envs.specs import make_spec

E2E_TOKEN = "e2e-admin-token-of-24-chars-or-more"
ADMIN = {"Authorization": f"Bearer {E2E_TOKEN}"}
ACTIONS = ["UP", "LEFT", "LEFT", "DOWN", "RIGHT", "UP", "UP"]
CODES = {"UP": 0, "DOWN": 1, "LEFT": 2, "RIGHT": 3, "INDICATE": 4}


@pytest.fixture
def db_url(tmp_path):
    return f"sqlite:///{tmp_path / 'e2e.db'}"


def test_real_server_serves_api_pages_and_a_participant(db_url, tmp_path):
    with ServerProcess(db_url, admin_token=E2E_TOKEN, log_path=tmp_path / "server.log") as server, \
            httpx.Client(base_url=server.url, timeout=30) as http:
        assert http.get("/api/health").json()["status"] == "ok"
        assert http.get("/openapi.json").status_code == 200
        home = http.get("/")
        assert home.status_code == 200 and "<html" in home.text.lower()
        assert http.get("/api/studies", headers=ADMIN).json()[0]["slug"] == "demo"
        joined = http.post("/api/studies/demo/participants", json={"pid": "E2E-1"}).json()
        h = {"X-Participant-Token": joined["token"]}
        http.post("/api/session/consent", headers=h)
        assert http.post("/api/session/instructions", headers=h).json()["phase"] == "practice"
        episode = http.post("/api/session/episode", headers=h).json()
        assert "level" not in episode and episode["target_cells"] is None
        r = http.post("/api/session/steps", headers=h, json={"seq": 1, "action": "RIGHT", "client_ts": 1.0})
        assert r.status_code == 200 and r.json()["step"] == 1
        chunked = http.post("/api/episodes", content=(b" " * 8192 for _ in range(20)),
                            headers={"Content-Type": "application/json"})
        assert chunked.status_code == 413  # no Content-Length, still refused at the limit
        agent = agent_episode(http, {"env": "gaussian", "level": 1_000_000_003, "agent": "greedy"})
        assert agent["done"] and http.get(f"/api/replays/{agent['replay_id']}/scene.png").status_code == 200


def test_kill_9_restart_loses_no_committed_step(db_url, tmp_path):
    log = tmp_path / "server.log"
    server = ServerProcess(db_url, admin_token=E2E_TOKEN, log_path=log).start()
    try:
        with httpx.Client(base_url=server.url, timeout=30) as http:
            episode = http.post("/api/episodes", json={"env": "gaussian", "level": 1_000_000_042}).json()
            answers = [http.post(f"/api/episodes/{episode['id']}/steps", json={"seq": i + 1, "action": a}).json()
                       for i, a in enumerate(ACTIONS[:-1])]
        server.kill()
        server = ServerProcess(db_url, admin_token=E2E_TOKEN, port=server.port, log_path=log).start()
        with httpx.Client(base_url=server.url, timeout=30) as http:
            state = http.get(f"/api/episodes/{episode['id']}").json()
            assert state["step"] == len(ACTIONS) - 1 and state["position"] == answers[-1]["position"]
            retry = http.post(f"/api/episodes/{episode['id']}/steps", json={"seq": len(ACTIONS) - 1, "action": ACTIONS[-2]})
            assert retry.json() == answers[-1]  # the stored answer survives the crash
            nxt = http.post(f"/api/episodes/{episode['id']}/steps", json={"seq": len(ACTIONS), "action": ACTIONS[-1]})
            assert nxt.status_code == 200
            # the same step through a local engine that replays the committed actions
            local = rebuild(make_spec("gaussian"), 1_000_000_042, [CODES[a] for a in ACTIONS[:-1]])
            last = local.step(np.array([CODES[ACTIONS[-1]]]))
            assert nxt.json()["position"] == last.position[0].tolist() and nxt.json()["step"] == len(ACTIONS)
            assert nxt.json()["reward"] == pytest.approx(float(last.reward[0]))
            view = http.get(f"/api/episodes/{episode['id']}/view.png")
            assert view.status_code == 200
    finally:
        server.stop()


def test_two_worker_processes_share_episodes_and_jobs(db_url, tmp_path):
    """`vsearch serve --workers 2`: fresh connections land on either worker; steps and jobs stay exactly-once."""
    import time

    with ServerProcess(db_url, admin_token=E2E_TOKEN, log_path=tmp_path / "server.log", workers=2) as server:
        episode = httpx.post(server.url + "/api/episodes", json={"env": "gaussian", "level": 1_000_000_007}).json()
        answers = []
        for i, action in enumerate(ACTIONS):  # a new connection per step, so both workers take steps
            r = httpx.post(f"{server.url}/api/episodes/{episode['id']}/steps", json={"seq": i + 1, "action": action})
            assert r.status_code == 200, r.text
            answers.append(r.json())
        expected = rebuild(make_spec("gaussian"), 1_000_000_007, [CODES[a] for a in ACTIONS])
        assert answers[-1]["position"] == expected.position[0].tolist()
        job = httpx.post(server.url + "/api/evaluations", json={"env": "gaussian", "agent": "exhaustive",
                                                                "episodes": 3, "runs": 2}).json()
        deadline = time.monotonic() + 60
        while (state := httpx.get(f"{server.url}/api/evaluations/{job['id']}").json())["status"] != "done":
            assert state["status"] in ("queued", "running") and time.monotonic() < deadline
            time.sleep(0.2)
        assert len(httpx.get(f"{server.url}/api/evaluations/{job['id']}/replays").json()) == 6
        assert len(httpx.get(f"{server.url}/api/studies", headers=ADMIN).json()) == 1  # one demo study, not two
