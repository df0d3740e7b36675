"""REST API through TestClient, on a fresh SQLite file per test."""

from __future__ import annotations

import io
import time
import zipfile
from dataclasses import asdict

import pytest
from fastapi.testclient import TestClient

from server.api.main import create_app
from server.core.settings import Settings
from server.testing import agent_episode
from vsearch_core.behaviour import episode_behaviour
from vsearch_core.replay import Replay

ADMIN = {"Authorization": "Bearer test-admin"}
LEVEL = 1_000_000_000


@pytest.fixture
def app(tmp_path):
    return create_app(Settings(database_url=f"sqlite:///{tmp_path / 'test.db'}", admin_token="test-admin",
                               runs_dir=tmp_path / "runs"))


@pytest.fixture
def client(app):
    with TestClient(app) as c:
        yield c


def new_episode(client, **kw) -> dict:
    body = {"env": "gaussian", "level": LEVEL, **kw}
    if "agent" in kw:  # answered at once, or as a play to poll (the first play also starts the agent processes)
        return agent_episode(client, body)
    r = client.post("/api/episodes", json=body)
    assert r.status_code == 201, r.text
    return r.json()


def test_health_envs_and_docs(client):
    assert client.get("/api/health").json()["status"] == "ok"
    envs = {e["name"]: e for e in client.get("/api/envs").json()}
    assert set(envs) == {"gaussian", "terrain", "camera"}
    assert envs["camera"]["grid"] == [10, 20] and envs["camera"]["wrap_cols"]
    assert "exhaustive" in envs["gaussian"]["agents"]
    assert client.get("/docs").status_code == 200
    assert "/api/episodes/{episode_id}/steps" in client.get("/openapi.json").json()["paths"]


def test_episode_steps_are_idempotent_by_seq(client):
    e = new_episode(client)
    assert e["step"] == 0 and not e["done"] and e["target_cells"] is None
    assert e["level"] == LEVEL and e["targets"] == 3
    url = f"/api/episodes/{e['id']}/steps"
    first = client.post(url, json={"seq": 1, "action": "UP", "client_ts": 12.5})
    assert first.status_code == 200
    again = client.post(url, json={"seq": 1, "action": "UP"})
    assert again.json() == first.json()  # the stored answer, not a second step
    assert client.get(f"/api/episodes/{e['id']}").json()["step"] == 1
    gap = client.post(url, json={"seq": 3, "action": "UP"})
    assert gap.status_code == 409 and "expected seq 2" in gap.json()["detail"]
    old = client.post(url, json={"seq": 1, "action": "DOWN"})
    assert old.status_code == 409
    assert client.post(url, json={"seq": 2, "action": "LEFT"}).json()["step"] == 2
    steps = client.get(f"/api/episodes/{e['id']}/steps").json()
    assert [s["seq"] for s in steps] == [1, 2] and steps[0]["client_ts"] == 12.5
    png = client.get(f"/api/episodes/{e['id']}/view.png")
    assert png.headers["content-type"] == "image/png" and png.content[:4] == b"\x89PNG"


def test_episode_plays_to_the_end_and_reveals_targets(app, client):
    e = new_episode(client)
    cells = app.state.db.session().get(__import__("server.core.models").core.models.Episode, e["id"]).target_cells
    pos, seq, resp = e["position"], 0, None
    for r, c in cells:  # walk to each target and indicate, like an oracle player
        while pos != [r, c]:
            action = "DOWN" if pos[0] < r else "UP" if pos[0] > r else "RIGHT" if pos[1] < c else "LEFT"
            seq += 1
            resp = client.post(f"/api/episodes/{e['id']}/steps", json={"seq": seq, "action": action}).json()
            pos = resp["position"]
        if resp is None or not resp["terminated"]:
            seq += 1
            resp = client.post(f"/api/episodes/{e['id']}/steps", json={"seq": seq, "action": "INDICATE"}).json()
    assert resp["terminated"] and resp["found"] == 3
    done = client.get(f"/api/episodes/{e['id']}").json()
    assert done["done"] and sorted(done["target_cells"]) == sorted(cells)
    assert done["metrics"]["success"] and done["replay_id"]
    more = client.post(f"/api/episodes/{e['id']}/steps", json={"seq": seq + 1, "action": "UP"})
    assert more.status_code == 409 and "over" in more.json()["detail"]
    replay = client.get(f"/api/replays/{done['replay_id']}").json()
    assert replay["player"] == "api" and len(replay["actions"]) == seq and len(replay["timestamps"]) == seq
    # where the steps went, counted from the stored path when the replay is read
    behaviour = replay["behaviour"]
    assert behaviour == asdict(episode_behaviour(Replay.from_dict(replay)))
    distinct = len(set(map(tuple, cells)))
    assert behaviour["moves"] + behaviour["presses"] == behaviour["steps"] == seq
    assert behaviour["presses"] - behaviour["wasted_presses"] == behaviour["target_cells"] == distinct


def test_agent_plays_an_episode_server_side(client):
    e = new_episode(client, agent="exhaustive")
    assert e["done"] and e["agent"] == "exhaustive" and e["replay_id"] and e["metrics"]["steps"] == e["step"]
    replay = client.get(f"/api/replays/{e['replay_id']}").json()
    assert replay["level"] == str(LEVEL) and replay["player"] == "agent" and len(replay["positions"]) == e["step"] + 1
    assert client.get(f"/api/replays/{e['replay_id']}/scene.png?upto=3").content[:4] == b"\x89PNG"
    assert client.get(f"/api/replays/{e['replay_id']}/memory/0.png").status_code == 404  # baselines have no map
    steps = client.get(f"/api/episodes/{e['id']}/steps").json()
    assert len(steps) == e["step"]
    rnd = client.get("/api/replays/random?player=agent").json()
    assert rnd["id"] == e["replay_id"] and rnd["url"] == f"/replays/{rnd['id']}"
    redirect = client.get("/api/replays/random", headers={"Accept": "text/html"}, follow_redirects=False)
    assert redirect.status_code == 307 and redirect.headers["location"] == rnd["url"]


@pytest.mark.parametrize("body, status, words", [
    ({"env": "nope", "level": 1}, 422, "unknown env"),
    ({"env": "gaussian", "level": -1}, 422, "level"),
    ({"env": "gaussian", "level": 2**70}, 422, "level"),
    ({"env": "gaussian", "level": 1, "grid": 99}, 422, "grid"),
    ({"env": "camera", "level": 1, "grid": [10, 10]}, 422, "camera"),
    ({"env": "gaussian", "level": 1, "agent": "/etc/passwd"}, 422, "unknown agent"),
    ({"env": "gaussian", "level": 1, "agent": "x.pt"}, 422, "unknown agent"),
    ({"env": "terrain", "level": 1, "agent": "handcrafted"}, 422, "only works"),
    ({"env": "gaussian"}, 422, "level"),
])
def test_bad_episode_requests_are_clear_4xx(client, body, status, words):
    r = client.post("/api/episodes", json=body)
    assert r.status_code == status and words in r.json()["detail"], r.text


def test_bad_ids_actions_and_bodies(client):
    assert client.get("/api/episodes/nope").status_code == 404
    assert client.post("/api/episodes/nope/steps", json={"seq": 1, "action": "UP"}).status_code == 404
    e = new_episode(client)
    r = client.post(f"/api/episodes/{e['id']}/steps", json={"seq": 1, "action": "JUMP"})
    assert r.status_code == 422 and "action" in r.json()["detail"]
    r = client.post(f"/api/episodes/{e['id']}/steps", content=b"{not json", headers={"Content-Type": "application/json"})
    assert r.status_code == 422
    for bad, words in (({"action": "UP"}, "seq: Field required"), ({"seq": 1, "action": "UP", "x": 1}, "x: Extra"),
                       ({"seq": 0, "action": "UP"}, "seq: Input should be greater"), (None, "body")):
        r = client.post(f"/api/episodes/{e['id']}/steps", json=bad)
        assert r.status_code == 422 and words in r.json()["detail"] and r.json()["errors"], r.text
    assert client.get(f"/api/episodes/{e['id']}").json()["step"] == 0  # nothing was stepped
    big = {"env": "gaussian", "level": 1, "pad": "x" * 70_000}
    r = client.post("/api/episodes", json=big)
    assert r.status_code == 413 and "too large" in r.json()["detail"]
    assert client.get("/api/replays/nope").status_code == 404
    assert client.get("/api/evaluations/nope").status_code == 404


def test_evaluation_job_reports_progress_metrics_and_replays(client):
    r = client.post("/api/evaluations", json={"env": "gaussian", "agent": "greedy", "episodes": 4, "runs": 2})
    assert r.status_code == 202
    job_id = r.json()["id"]
    deadline = time.monotonic() + 60
    while (job := client.get(f"/api/evaluations/{job_id}").json())["status"] in ("queued", "running"):
        assert time.monotonic() < deadline
        time.sleep(0.1)
    assert job["status"] == "done" and job["progress"] == {"done": 8, "total": 8}
    m = job["metrics"]
    assert m["env"] == "gaussian" and m["agent"] == "greedy" and m["runs"] == 2 and m["episodes"] == 4
    assert set(m["spl"]) == {"mean", "std"} and 0 < m["spl"]["mean"] <= 1
    assert set(m["behaviour"]) == {"all", "over_2x_median"} and m["behaviour"]["all"]["episodes"] == 8
    assert m["behaviour"]["all"]["passed_over_share"] == 0  # greedy's oracle detector never walks past a target
    refs = client.get(f"/api/evaluations/{job_id}/replays").json()
    assert len(refs) == 8
    assert client.get("/api/replays", headers=ADMIN, params={"evaluation": job_id}).json()[0]["player"] == "agent"
    rows = client.get("/api/results").json()
    assert any(row["agent"] == "greedy" and row["kind"] == "baseline" for row in rows["rows"])
    assert any(row["agent"] == "human" for row in rows["thesis"])
    assert any(j["id"] == job_id for j in client.get("/api/evaluations").json())


def test_evaluation_rejects_bad_agents_now(client):
    r = client.post("/api/evaluations", json={"env": "gaussian", "agent": "../../secret.pt", "episodes": 1, "runs": 1})
    assert r.status_code == 422
    r = client.post("/api/evaluations", json={"env": "gaussian", "agent": "random", "episodes": 1000})
    assert r.status_code == 422


def test_admin_endpoints_need_the_token(client):
    assert client.get("/api/replays").status_code == 401
    assert client.get("/api/replays", headers={"Authorization": "Bearer wrong"}).status_code == 401
    assert client.get("/api/replays", headers=ADMIN).status_code == 200
    assert client.get("/api/studies").status_code == 401
    assert client.get("/api/studies/demo/export").status_code == 401
    assert client.post("/api/policies", files={"file": ("a.pt", b"PK\x03\x04")}).status_code == 401


def test_policy_upload_is_stored_and_listed(client, tmp_path):
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as z:
        z.writestr("archive/data.pkl", b"not really a policy")
    r = client.post("/api/policies", headers=ADMIN, files={"file": ("mine.pt", buf.getvalue())})
    assert r.status_code == 422 and str(tmp_path) not in r.text  # a zip, but not a vsearch checkpoint
    assert client.post("/api/policies", headers=ADMIN, files={"file": ("x.pt", b"hello")}).status_code == 422
    assert client.post("/api/policies", headers=ADMIN, files={"file": ("x.txt", b"PK\x03\x04")}).status_code == 422
    listed = {p["name"]: p for p in client.get("/api/policies").json()}
    assert listed["exhaustive"]["kind"] == "baseline" and listed["handcrafted"]["envs"] == ["gaussian"]
    assert {"temporal", "spatial"} <= set(listed) and listed["spatial"]["kind"] == "shipped"
    assert not list((tmp_path / "test.db.data" / "policies").glob("*"))  # refused uploads leave nothing behind


def test_generated_admin_token_persists(tmp_path):
    url = f"sqlite:///{tmp_path / 'tok.db'}"
    first = create_app(Settings(database_url=url))
    second = create_app(Settings(database_url=url))
    assert first.state.admin_token_generated and not second.state.admin_token_generated
    token = first.state.admin_token
    assert len(token) >= 24 and second.state.admin_token is None  # only its hash is kept
    assert first.state.admin_token_hash == second.state.admin_token_hash
    with TestClient(second) as c:  # the token still opens the admin endpoints after a restart
        assert c.get("/api/studies", headers={"Authorization": f"Bearer {token}"}).status_code == 200
    assert token.encode() not in (tmp_path / "tok.db").read_bytes()
    assert (tmp_path / "tok.db.data" / "admin-token").read_text().strip() == token
    assert (tmp_path / "tok.db").stat().st_mode & 0o077 == 0 and (tmp_path / "tok.db.data").stat().st_mode & 0o077 == 0


def test_pages_are_served_or_clearly_missing(client, monkeypatch, tmp_path):
    for path in ("/", "/play/demo", "/replays/abc", "/replays/compare", "/results", "/admin"):
        r = client.get(path)
        assert r.status_code == 200 and "html" in r.headers["content-type"] and "<html" in r.text.lower(), path
    # a checkout without the web UI says so, instead of failing obscurely
    from server.api.routers import pages

    monkeypatch.setattr(pages, "WEBUI_DIR", tmp_path / "no-webui")
    r = client.get("/results")
    assert r.status_code == 503 and "not installed" in r.text
    assert client.get("/static/../server/api/main.py").status_code == 404
    assert client.get("/static/nope.js").status_code == 404


def test_results_lists_learning_curves(app, client, tmp_path):
    import numpy as np

    from vsearch_core.viz import encode_png

    (tmp_path / "runs" / "gaussian-spatial").mkdir(parents=True)
    (tmp_path / "runs" / "gaussian-spatial" / "curve.png").write_bytes(encode_png(np.zeros((4, 4, 3), np.uint8)))
    curves = client.get("/api/results").json()["curves"]
    assert curves == ["/api/results/curves/gaussian-spatial__curve.png"]
    assert client.get(curves[0]).content[:4] == b"\x89PNG"
    assert client.get("/api/results/curves/..__secret.png").status_code == 404


def _orphan_job(url: str, job_id: str) -> None:
    """A job row as a process killed mid-run leaves it: running, half done."""
    from server.core import models

    app = create_app(Settings(database_url=url, admin_token="x"))
    with app.state.db.session() as s:
        s.add(models.Evaluation(id=job_id, env="gaussian", grid_h=10, grid_w=10, agent="exhaustive", episodes=2,
                                runs=1, status="running", done=1, total=2))
        s.commit()
    app.state.db.dispose()


def test_unfinished_jobs_are_resumed_after_a_restart(tmp_path):
    url = f"sqlite:///{tmp_path / 'jobs.db'}"
    _orphan_job(url, "orphan")
    with TestClient(create_app(Settings(database_url=url, admin_token="x"))) as c:
        deadline = time.monotonic() + 60
        while (job := c.get("/api/evaluations/orphan").json())["status"] != "done":
            assert job["status"] in ("queued", "running") and time.monotonic() < deadline
            time.sleep(0.1)
        assert job["progress"] == {"done": 2, "total": 2} and len(c.get("/api/evaluations/orphan/replays").json()) == 2


def test_unfinished_jobs_can_be_marked_failed_instead(tmp_path):
    url = f"sqlite:///{tmp_path / 'jobs.db'}"
    _orphan_job(url, "orphan")
    with TestClient(create_app(Settings(database_url=url, admin_token="x", resume_jobs=False))) as c:
        job = c.get("/api/evaluations/orphan").json()
        assert job["status"] == "failed" and "stopped" in job["error"]


def test_memory_maps_of_a_spatial_replay(app, client):
    """A replay with memory maps (as the spatial agent records) serves a PCA colour map per step."""
    import numpy as np

    from server.services.recording import replay_row
    from vsearch_core.replay import Replay, memory_to_bytes

    rng = np.random.default_rng(0)
    memory = np.zeros((4, 8, 10, 10), np.float32)
    for t in range(1, 4):
        memory[t:, :, 0, t] = rng.normal(size=8)  # the cell written at step t keeps its vector
    replay = Replay(env="gaussian", grid=(10, 10), level=LEVEL, player="agent", agent="spatial",
                    actions=[3, 3, 3], positions=[(0, 0), (0, 1), (0, 2), (0, 3)], found_steps=[],
                    target_cells=[(5, 5), (6, 6), (7, 7)])
    row = replay_row(replay, memory=memory_to_bytes(memory))
    with app.state.db.session() as s:
        s.add(row)
        s.commit()
    data = client.get(f"/api/replays/{row.id}").json()
    assert data["has_memory"] and data["agent"] == "spatial"
    first = client.get(f"/api/replays/{row.id}/memory/0.png")
    last = client.get(f"/api/replays/{row.id}/memory/3.png", params={"cell_px": 8})
    assert first.status_code == last.status_code == 200 and first.content != last.content
    assert client.get(f"/api/replays/{row.id}/memory/4.png").status_code == 404
    assert client.get(f"/api/replays/{row.id}/memory/-1.png").status_code == 422


def test_uploaded_spatial_checkpoint_plays_with_memory_maps(client, tmp_path):
    """Upload an (untrained) spatial agent, have it play on the server, and read its PCA memory maps."""
    import torch

    from vsearch_core.agents.actor_critic import make_agent
    from vsearch_core.agents.checkpoint import save_checkpoint

    torch.manual_seed(0)
    path = save_checkpoint(tmp_path / "tiny_spatial.pt", make_agent("spatial", (3, 3)), env="gaussian",
                           train_levels=None, config={}, global_step=0)
    r = client.post("/api/policies", headers=ADMIN, files={"file": ("tiny_spatial.pt", path.read_bytes())})
    assert r.status_code == 201, r.text
    policy_id = r.json()["id"]
    assert (tmp_path / "test.db.data" / "policies" / f"{policy_id}.pt").is_file()
    listed = {p["name"]: p for p in client.get("/api/policies").json()}
    assert listed[policy_id]["kind"] == "uploaded" and listed[policy_id]["envs"] == ["gaussian"]
    assert "spatial agent for gaussian 3x3" in listed[policy_id]["detail"]
    job = client.post("/api/evaluations", json={"env": "gaussian", "grid": 3, "agent": policy_id, "episodes": 2, "runs": 1})
    assert job.status_code == 202
    deadline = time.monotonic() + 60
    while client.get(f"/api/evaluations/{job.json()['id']}").json()["status"] in ("queued", "running"):
        assert time.monotonic() < deadline
        time.sleep(0.1)
    done = client.get(f"/api/evaluations/{job.json()['id']}").json()
    assert done["status"] == "done", done
    first = client.get(f"/api/evaluations/{job.json()['id']}/replays").json()[0]["id"]
    assert client.get(f"/api/replays/{first}").json()["has_memory"]
    wrong_grid = client.post("/api/episodes", json={"env": "gaussian", "level": LEVEL, "agent": policy_id})
    assert wrong_grid.status_code == 422 and str(tmp_path) not in wrong_grid.text
    e = new_episode(client, agent=policy_id, grid=3, seed=1)
    assert e["done"] and e["replay_id"]
    replay = client.get(f"/api/replays/{e['replay_id']}").json()
    assert replay["has_memory"] and replay["agent"] == policy_id
    png = client.get(f"/api/replays/{e['replay_id']}/memory/{e['step']}.png")
    assert png.status_code == 200 and png.content[:4] == b"\x89PNG"


def test_body_limit_without_content_length(client):
    def chunks():
        for _ in range(20):
            yield b" " * 8192

    r = client.post("/api/episodes", content=chunks(), headers={"Content-Type": "application/json"})
    assert r.status_code == 413 and "too large" in r.json()["detail"]


def test_two_server_processes_share_an_episode(tmp_path):
    """Two apps on one database (as several workers): alternate steps stay consistent and exactly once."""
    from server.core.live import rebuild
    from vsearch_core.envs.specs import make_spec

    url = f"sqlite:///{tmp_path / 'shared.db'}"
    a, b = (TestClient(create_app(Settings(database_url=url, admin_token="x"))) for _ in range(2))
    with a, b:
        e = a.post("/api/episodes", json={"env": "gaussian", "level": LEVEL}).json()
        actions = ["UP", "LEFT", "LEFT", "DOWN", "RIGHT", "RIGHT", "UP", "INDICATE"]
        answers = [(a if i % 2 == 0 else b).post(f"/api/episodes/{e['id']}/steps", json={"seq": i + 1, "action": act}).json()
                   for i, act in enumerate(actions)]
        expected = rebuild(make_spec("gaussian"), LEVEL, [["UP", "DOWN", "LEFT", "RIGHT", "INDICATE"].index(x) for x in actions])
        assert answers[-1]["position"] == expected.position[0].tolist()
        assert b.post(f"/api/episodes/{e['id']}/steps", json={"seq": 8, "action": "INDICATE"}).json() == answers[-1]
        assert len(a.get(f"/api/episodes/{e['id']}/steps").json()) == len(actions)


def test_results_lists_the_shipped_policies(client):
    import json

    from vsearch_core.agents.policy import SHIPPED_DIR

    shipped = json.loads((SHIPPED_DIR / "metrics.json").read_text())
    shipped.pop("generated_by")  # the command that writes the file, beside one entry per policy
    rows = client.get("/api/results/policies").json()
    assert {r["name"] for r in rows} == set(shipped)
    for row in rows:
        m = shipped[row["name"]]
        assert row["env_steps"] == m["env_steps"] and row["sampled"]["length"]["mean"] == m["test"]["length"]["mean"]
        assert (row["argmax"] is None) == ("test_argmax" not in m)
        if row["curve"]:
            assert client.get(row["curve"]).content[:4] == b"\x89PNG"
        assert (row["lengths"] is not None) == (SHIPPED_DIR / f"lengths_{row['name']}.png").is_file()
        if row["lengths"]:
            assert client.get(row["lengths"]).content[:4] == b"\x89PNG"
    assert any(row["lengths"] for row in rows)  # the campaign drew terrain spatial's
    assert client.get("/api/results/policies/gaussian_temporal/lengths.png").status_code == 404
    assert client.get("/api/results/policies/..__x.png").status_code == 404
    assert client.get("/api/results/policies/nope.png").status_code == 404


def test_docs_work_offline(client):
    """Swagger UI's assets come from the server itself, never a CDN."""
    page = client.get("/docs")
    assert page.status_code == 200 and "cdn.jsdelivr" not in page.text and "unpkg" not in page.text
    for asset in ("swagger-ui-bundle.js", "swagger-ui.css"):
        assert f"/static-offline-docs/{asset}" in page.text
        got = client.get(f"/static-offline-docs/{asset}")
        assert got.status_code == 200 and len(got.content) > 10_000


def test_favicon_and_a_cut_short_play_link(client):
    icon = client.get("/favicon.ico")
    assert icon.status_code == 200 and icon.content[:4] == b"\x89PNG"
    for path in ("/play/", "/play"):
        page = client.get(path)
        assert page.status_code == 200 and "text/html" in page.headers["content-type"]


def test_a_fresh_server_has_a_replay_to_watch(client):
    """Issue 12: the home page's tile works on a fresh server; the replay is on a training level."""
    from server.api.routers.replays import SHOWCASE

    first = client.get("/api/replays/random?player=agent")
    assert first.status_code == 200, first.text
    replay = client.get(first.json()["url"].replace("/replays/", "/api/replays/")).json()
    assert (replay["env"], replay["agent"], int(replay["level"])) == SHOWCASE and replay["player"] == "agent"
    assert int(replay["level"]) < 1_000_000_000  # never a test level (the demo study's trials are test levels)
    again = client.get("/api/replays/random?player=agent").json()
    assert again["id"] == first.json()["id"]  # recorded once, not per request
    assert len(client.get("/api/replays").json()) == 1


def test_watch_plays_an_agent_on_a_test_level_once_and_compares(client):
    first = client.get("/api/replays/watch", params={"env": "gaussian", "agent": "greedy", "versus": "exhaustive"})
    assert first.status_code == 200, first.text
    body = first.json()
    a, b = body["url"].removeprefix("/replays/compare?a=").split("&b=")
    assert a == body["id"] and a != b
    ra, rb = client.get(f"/api/replays/{a}").json(), client.get(f"/api/replays/{b}").json()
    assert (ra["agent"], rb["agent"]) == ("greedy", "exhaustive") and ra["level"] == rb["level"] == str(LEVEL)
    again = client.get("/api/replays/watch", params={"env": "gaussian", "agent": "greedy", "versus": "exhaustive"})
    assert again.json() == body  # played once, then reused
    page = client.get("/api/replays/watch", params={"env": "gaussian", "agent": "greedy"},
                      headers={"accept": "text/html"}, follow_redirects=False)
    assert page.status_code == 307 and page.headers["location"] == f"/replays/{a}"
    for params in ({"env": "gaussian", "agent": "nope"}, {"env": "nope", "agent": "greedy"},
                   {"env": "gaussian", "agent": "greedy", "level": 5},
                   {"env": "gaussian", "agent": "greedy", "level": 2**62}):
        assert client.get("/api/replays/watch", params=params).status_code == 422, params


def test_results_rows_name_the_thesis_row_they_are_judged_against(client):
    rows = client.get("/api/results").json()["rows"]
    by = {(r["env"], r["agent"]): r for r in rows}
    assert by[("gaussian", "exhaustive")]["thesis_agent"] == "exhaustive"
    assert by[("camera", "spatial")]["thesis_agent"] == "spatial"
    # handcrafted has a thesis row on gaussian only
    assert all(r["thesis_agent"] in (None, r["agent"], "human") for r in rows)
    assert all((r["thesis_agent"] is None) == (r["verdict"] is None) for r in rows if r["kind"] != "human")


def test_scene_cache_lives_on_the_app_and_is_bounded_by_the_settings(tmp_path):
    from server.services.recording import replay_row
    from vsearch_core.replay import Replay

    app = create_app(Settings(database_url=f"sqlite:///{tmp_path / 'c.db'}", scene_cache=2, create_demo=False))
    ids = []
    with app.state.db.session() as s:
        for level in (3, 4, 5):
            row = replay_row(Replay(env="gaussian", grid=(10, 10), level=level, player="agent", agent="x",
                                    actions=[1], positions=[(0, 0), (1, 0)], found_steps=[], target_cells=[(5, 5)] * 3))
            s.add(row)
            ids.append(row.id)
        s.commit()
    scenes = app.state.caches.scenes
    with TestClient(app) as c:
        for rid in ids:
            assert c.get(f"/api/replays/{rid}/scene.png").status_code == 200
        assert len(scenes) == 2 and scenes.loads == 3
        assert c.get(f"/api/replays/{ids[-1]}/scene.png").status_code == 200
        assert scenes.loads == 3  # the most recent level was kept
        assert c.get(f"/api/replays/{ids[0]}/scene.png").status_code == 200
        assert scenes.loads == 4 and len(scenes) == 2  # the first was dropped


def test_an_agent_episode_that_plays_on_is_answered_202_and_polled(tmp_path):
    """No request waits for a long agent episode: past `agent_wait_s` the answer is 202 with a play,
    which says `playing` until the episode is stored, then `done` with it."""
    app = create_app(Settings(database_url=f"sqlite:///{tmp_path / 'p.db'}", agent_wait_s=0.0, create_demo=False))
    with TestClient(app) as c:
        r = c.post("/api/episodes", json={"env": "gaussian", "level": LEVEL, "agent": "exhaustive"})
        assert r.status_code == 202, r.text
        play = r.json()
        assert play["status"] == "playing" and play["episode"] is None and r.headers["Location"] == play["url"]
        deadline = time.monotonic() + 120  # the agent process starts cold (torch); a loaded machine takes its time
        while time.monotonic() < deadline:
            play = c.get(play["url"]).json()
            if play["status"] != "playing":
                break
            time.sleep(0.05)
        assert play["status"] == "done", play
        e = play["episode"]
        assert e["done"] and e["agent"] == "exhaustive" and e["level"] == LEVEL and e["replay_id"]
        assert c.get(f"/api/episodes/{e['id']}").json() == e
        assert len(c.get(f"/api/episodes/{e['id']}/steps").json()) == e["step"]
        assert c.get("/api/episodes/plays/nope").status_code == 404


def test_a_play_that_fails_says_why_and_a_restart_fails_the_plays_it_left(tmp_path):
    from server.core import models

    url = f"sqlite:///{tmp_path / 'f.db'}"
    app = create_app(Settings(database_url=url, agent_wait_s=0.0, create_demo=False, agent_workers=0))
    with TestClient(app) as c:
        r = c.post("/api/episodes", json={"env": "terrain", "level": LEVEL, "agent": "handcrafted"})
        if r.status_code == 202:  # the refusal came after the wait: the play records it
            for _ in range(100):
                play = c.get(r.json()["url"]).json()
                if play["status"] != "playing":
                    break
                time.sleep(0.05)
            assert play["status"] == "failed" and "only works" in play["error"]
        else:
            assert r.status_code == 422 and "only works" in r.text
        with app.state.db.session() as s:
            s.add(models.Play(id="left", status="playing", env="gaussian", agent="spatial", level=1))
            s.commit()
    with TestClient(create_app(Settings(database_url=url, create_demo=False))) as c:
        play = c.get("/api/episodes/plays/left").json()
        assert play["status"] == "failed" and "server stopped" in play["error"]


def test_the_step_endpoints_document_their_bodies_and_answers(client):
    """The key-press endpoints read their bodies themselves (server/api/hotpath.py); /docs still shows both shapes."""
    paths = client.get("/openapi.json").json()["paths"]
    for path, answer in (("/api/episodes/{episode_id}/steps", "StepPublic"), ("/api/session/steps", "SessionStepPublic")):
        post = paths[path]["post"]
        body = post["requestBody"]["content"]["application/json"]["schema"]
        assert post["requestBody"]["required"] and {"seq", "action"} <= set(body["properties"]) and "seq" in body["required"]
        assert post["responses"]["200"]["content"]["application/json"]["schema"]["$ref"].endswith("/" + answer)
