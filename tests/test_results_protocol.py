"""Table 4.1 on /results holds only protocol rows: an anonymous evaluation is listed apart and never replaces one."""

from __future__ import annotations

import time

import httpx
from fastapi.testclient import TestClient

from server.api.main import create_app
from server.core import models
from server.core.settings import Settings
from server.testing import ServerProcess
from vsearch_core.envs.specs import NUM_TEST_LEVELS, NUM_TEST_RUNS

TOKEN = "results-admin-token-0123456789"  # a served token has at least 24 characters
ADMIN = {"Authorization": f"Bearer {TOKEN}"}


def wait_done(http, job_id: str, headers=None, timeout: float = 120) -> dict:
    deadline = time.monotonic() + timeout
    while (job := http.get(f"/api/evaluations/{job_id}", headers=headers).json())["status"] in ("queued", "running"):
        assert time.monotonic() < deadline, job
        time.sleep(0.2)
    assert job["status"] == "done", job
    return job


def protocol_row(rows: list[dict], env: str, agent: str) -> dict:
    (row,) = [r for r in rows if (r["env"], r["agent"]) == (env, agent)]
    return row


def test_an_anonymous_small_evaluation_leaves_the_protocol_row_on_a_real_server(tmp_path):
    with ServerProcess(f"sqlite:///{tmp_path / 'r.db'}", admin_token=TOKEN,
                       log_path=tmp_path / "server.log") as server, \
            httpx.Client(base_url=server.url, timeout=30) as http:
        before = protocol_row(http.get("/api/results").json()["rows"], "gaussian", "greedy")
        assert (before["runs"], before["episodes"]) == (NUM_TEST_RUNS, NUM_TEST_LEVELS)
        queued = http.post("/api/evaluations", json={"env": "gaussian", "agent": "greedy", "episodes": 5, "runs": 1})
        assert queued.status_code == 202, queued.text
        job = wait_done(http, queued.json()["id"])
        data = http.get("/api/results").json()
        after = protocol_row(data["rows"], "gaussian", "greedy")
        assert after == before  # the same row, verdict and all
        assert not any(job["id"] in r["source"] for r in data["rows"])
        (listed,) = [a for a in data["anonymous"] if a["id"] == job["id"]]
        assert (listed["runs"], listed["episodes"], listed["full_protocol"]) == (1, 5, False)
        assert listed["source"] == f"anonymous evaluation {job['id']}"
        assert listed["length"]["mean"] == job["metrics"]["length"]["mean"]
        page = http.get("/results")
        assert page.status_code == 200 and "/static/results.js" in page.text


def _done(app, **kw) -> str:
    """A finished evaluation row, as a job leaves it, without playing it (the rule is what is tested)."""
    metrics = {"env": kw["env"], "agent": kw["agent"], "runs": kw["runs"], "episodes": kw["episodes"],
               **{m: {"mean": kw.pop("mean", 0.5), "std": 0.0} for m in ("spl", "success", "length")}}
    metrics["length"] = {"mean": kw.pop("length", 100.0), "std": 0.0}
    job = models.Evaluation(id=models.new_id(), grid_h=10, grid_w=10, status="done", done=1, total=1,
                            metrics=metrics, created_at=models.utcnow(), finished_at=models.utcnow(), **kw)
    with app.state.db.session() as session:
        session.add(job)
        session.commit()
    return job.id


def test_only_the_admin_s_runs_become_rows_and_only_a_full_one_replaces_a_shipped_row(tmp_path):
    app = create_app(Settings(database_url=f"sqlite:///{tmp_path / 'r.db'}", admin_token=TOKEN,
                              runs_dir=tmp_path / "runs", create_demo=False))
    with TestClient(app) as client:
        shipped = protocol_row(client.get("/api/results").json()["rows"], "gaussian", "greedy")
        full = dict(env="gaussian", agent="greedy", episodes=NUM_TEST_LEVELS, runs=NUM_TEST_RUNS)
        anon_full = _done(app, **full, client="10.0.0.9", length=1.0)
        anon_small = _done(app, env="gaussian", agent="greedy", episodes=5, runs=1, client="10.0.0.9", length=2.0)
        admin_small = _done(app, env="gaussian", agent="greedy", episodes=5, runs=1, client="admin", length=3.0)
        admin_argmax = _done(app, **full, client="admin", deterministic=True, length=4.0)
        data = client.get("/api/results").json()
        assert protocol_row(data["rows"], "gaussian", "greedy") == shipped  # none of the four is a protocol row by the admin
        assert [a["id"] for a in data["anonymous"]] == [anon_small, anon_full]  # newest first
        assert [a["full_protocol"] for a in data["anonymous"]] == [False, True]
        assert not {admin_small, admin_argmax} & {a["id"] for a in data["anonymous"]}

        admin_full = _done(app, **full, client="admin", length=5.0)
        row = protocol_row(client.get("/api/results").json()["rows"], "gaussian", "greedy")
        assert row["source"] == f"evaluation {admin_full}" and row["length"]["mean"] == 5.0
        # where no shipped row exists, the admin's run is the row, whatever its size
        small = _done(app, env="gaussian", agent="nobody-shipped", episodes=5, runs=1, client="admin", length=6.0)
        assert protocol_row(client.get("/api/results").json()["rows"], "gaussian", "nobody-shipped")["source"] == \
            f"evaluation {small}"
