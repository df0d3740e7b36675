"""Humans against agents on a study's levels, compared fairly: one column per agent, the human row's
participants only, the protocol's step limit for the agents too, and 64-bit level ids sent exactly."""

from __future__ import annotations

import re
import time

import pytest
from fastapi.testclient import TestClient
from test_server_session import ADMIN, Recorder

from server.api.main import create_app
from server.core.settings import Settings
from vsearch_core.envs.specs import STUDY_LEVEL_START

STEP_LIMIT = 4
PROTOCOL = f"""
slug = "fair"
env = "gaussian"
grid = [5, 5]
n_examples = 0
preview = false

[trials]
count = 2
pool = 2  # every participant plays both levels (a larger pool spreads them: tests/test_study_places.py)
step_limit = {STEP_LIMIT}
time_limit_s = 90
"""


@pytest.fixture
def client(tmp_path):
    app = create_app(Settings(database_url=f"sqlite:///{tmp_path / 'fair.db'}", admin_token="test-admin",
                              joins_per_minute=100, joins_per_client_per_minute=100, create_demo=False))
    with TestClient(app) as c:
        assert c.post("/api/studies", json={"protocol": PROTOCOL}, headers=ADMIN).status_code == 201
        yield c


def play_trial(p: Recorder) -> None:
    """One trial, played up to the protocol's step limit (a wall press still counts as a step)."""
    episode = p.call("POST", "/api/session/episode").json()
    p.seq = episode["step"]
    while not (answer := p.step("UP").json())["done"]:
        pass
    assert answer["truncated"] and answer["step"] == STEP_LIMIT


def participant(client, pid: str, trials: int) -> str:
    p = Recorder(client, pid, slug="fair")
    p.call("POST", "/api/session/consent")
    assert p.call("POST", "/api/session/instructions").json()["phase"] == "trials"
    for _ in range(trials):
        play_trial(p)
        p.call("POST", "/api/session/next")
    return p.joined["participant_id"]


def evaluate(client, agent: str, runs: int) -> str:
    r = client.post("/api/admin/studies/fair/evaluations", json={"agent": agent, "runs": runs}, headers=ADMIN)
    assert r.status_code == 202, r.text
    job = r.json()["id"]
    deadline = time.monotonic() + 120
    while client.get(f"/api/evaluations/{job}", headers=ADMIN).json()["status"] in ("queued", "running"):
        assert time.monotonic() < deadline
        time.sleep(0.1)
    assert client.get(f"/api/evaluations/{job}", headers=ADMIN).json()["status"] == "done"
    return job


def test_compare_has_a_column_per_agent_the_counted_humans_and_the_protocol_step_limit(client):
    done = participant(client, "P-done", trials=2)
    excluded = participant(client, "P-excluded", trials=2)
    participant(client, "P-midway", trials=1)  # still active: one trial replay, not counted
    r = client.post(f"/api/admin/participants/{excluded}/status", json={"status": "excluded", "reason": "test"},
                    headers=ADMIN)
    assert r.json()["status"] == "excluded"
    exhaustive = evaluate(client, "exhaustive", runs=1)
    evaluate(client, "random", runs=2)

    compare = client.get("/api/admin/studies/fair/compare", headers=ADMIN).json()
    assert compare["human"]["runs"] == 1  # the human row: P-done alone
    assert [c["agent"] for c in compare["columns"]] == ["exhaustive", "random"]
    assert compare["step_limit"] == STEP_LIMIT and compare["env_max_steps"] == 1000
    assert all(e["max_steps"] == STEP_LIMIT for e in compare["evaluations"])
    humans = [h for lv in compare["levels"] for h in lv["humans"]]
    assert {h["participant_id"] for h in humans} == {done} and len(humans) == 2  # exactly the human row's people
    for lv in compare["levels"]:
        assert isinstance(lv["level"], str) and int(lv["level"]) >= STUDY_LEVEL_START
        assert [len(lv["agents"][a]) for a in ("exhaustive", "random")] == [1, 2]
        assert lv["agents"]["exhaustive"][0]["evaluation_id"] == exhaustive
        # the agents stop where the participants stop (the exhaustive sweep needs far more than 4 steps)
        assert all(run["steps"] <= STEP_LIMIT for runs in lv["agents"].values() for run in runs)
        assert lv["agents"]["exhaustive"][0]["steps"] == STEP_LIMIT
        replay = client.get(f"/api/replays/{lv['agents']['exhaustive'][0]['replay_id']}", headers=ADMIN).json()
        assert replay["level"] == lv["level"] and len(replay["actions"]) == STEP_LIMIT

    page = client.get("/admin/studies/fair", headers=ADMIN).text
    assert re.findall(r'data-testid="agent-column">([^<]+)<', page) == ["exhaustive", "random"]
    limits = re.search(r'data-testid="compare-limits">([^<]+)<', page).group(1)
    assert f"stops at {STEP_LIMIT} steps" in limits and "90 s time limit" in limits and "participants only" in limits
    for lv in compare["levels"]:  # the exact 64-bit id, and the humans column counts the human row's one person
        row = re.search(rf'<tr data-testid="level" data-level="{lv["level"]}">(.*?)</tr>', page).group(1)
        cells = re.findall(r"<td[^>]*>(.*?)</td>", row)
        assert cells[1] == lv["level"] and cells[2] == "1"
        assert cells[5] == "1" and cells[8] == "2"  # exhaustive's one run, random's two, in columns of their own
        assert row.count('data-testid="compare-link"') == 2


def test_a_newer_evaluation_of_an_agent_replaces_its_column_not_adds_to_it(client):
    participant(client, "P-one", trials=2)
    evaluate(client, "random", runs=1)
    newer = evaluate(client, "random", runs=2)
    compare = client.get("/api/admin/studies/fair/compare", headers=ADMIN).json()
    assert compare["columns"] == [{"agent": "random", "evaluation_id": newer, "status": "done"}]
    assert all(len(lv["agents"]["random"]) == 2 for lv in compare["levels"])
    assert len(compare["evaluations"]) == 2  # both are still listed with their metrics
