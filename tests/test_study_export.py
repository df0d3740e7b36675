"""Analysis-ready study exports: the tidy trials table, the codebook, and the CLI's choice of database."""

from __future__ import annotations

import csv
import io
import json
from datetime import datetime, timedelta

import pandas as pd
import pytest
from fastapi.testclient import TestClient

from server.api.main import create_app
from server.core.settings import Settings
from studies.export import CODEBOOK, TABLES, codebook, columns, to_csv, trial_rows
from vsearch_core.cli import main as vsearch

ADMIN = {"Authorization": "Bearer test-admin"}
T0 = 1_700_000_000_000.0  # browser epoch ms
MINIMAL = """
slug = "empty"
env = "gaussian"
[trials]
levels = [4611686018427387904, 4611686018427387905, 4611686018427387906, 4611686018427387907]  # the study range
"""


class Player:
    def __init__(self, client: TestClient, pid: str):
        self.client = client
        self.joined = client.post("/api/studies/demo/participants", json={"pid": pid}).json()
        self.headers = {"X-Participant-Token": self.joined["token"]}
        self.seq = 0

    def post(self, url: str, **kw) -> dict:
        r = self.client.post(url, headers=self.headers, **kw)
        assert r.status_code == 200, r.text
        return r.json()

    def step(self, action: str) -> dict:
        self.seq += 1
        return self.post("/api/session/steps", json={"seq": self.seq, "action": action, "client_ts": T0 + 100 * self.seq})

    def episode(self, *, detour: bool) -> None:
        """Oracle play; a detour adds a false alarm, a revisit and 500 ms away from the page."""
        episode = self.post("/api/session/episode")
        self.seq = episode["step"]
        secret = self.client.get(f"/api/admin/participants/{self.joined['participant_id']}/episode", headers=ADMIN).json()
        pos, last = episode["position"], None
        if detour:
            self.post("/api/session/events", json={"events": [
                {"type": "blur", "client_ts": T0 + 10}, {"type": "focus", "client_ts": T0 + 510}]})
            if pos not in secret["target_cells"]:
                last = self.step("INDICATE")
            there, back = ("UP", "DOWN") if pos[0] > 0 else ("DOWN", "UP")
            self.step(there)
            last = self.step(back)
            pos = last["position"]
        for r, c in secret["target_cells"]:
            while pos != [r, c] and not (last and last["done"]):
                last = self.step("DOWN" if pos[0] < r else "UP" if pos[0] > r else "RIGHT" if pos[1] < c else "LEFT")
                pos = last["position"]
            if not (last and last["done"]):
                last = self.step("INDICATE")
        assert last["done"]

    def complete(self) -> None:
        self.post("/api/session/consent")
        s = self.post("/api/session/instructions")
        first_trial = True
        while s["phase"] in ("practice", "trials"):
            self.episode(detour=s["phase"] == "trials" and first_trial)
            first_trial = first_trial and s["phase"] != "trials"
            s = self.post("/api/session/next")
        assert s["phase"] == "questionnaire"
        assert self.post("/api/session/questionnaire",
                         json={"answers": {"difficulty": "2", "strategy": "blue first, then near"}})["phase"] == "complete"


@pytest.fixture(scope="module")
def played(tmp_path_factory):
    """A database with the demo study: one participant who completed it, one who only joined."""
    path = tmp_path_factory.mktemp("study") / "study.db"
    url = f"sqlite:///{path}"
    app = create_app(Settings(database_url=url, admin_token="test-admin"))
    with TestClient(app) as client:
        Player(client, "P-done").complete()
        Player(client, "P-joined")
        yield url, client


def _export(tmp_path, url, *extra) -> list[str]:
    out = tmp_path / "out"
    assert vsearch(["study", "export", "demo", "--db", url, "--out", str(out), *extra]) == 0
    return sorted(p.name for p in out.iterdir())


def _book(path) -> set[tuple[str, str]]:
    return {(r["table"], r["column"]) for r in csv.DictReader(path.open())}


def test_cli_export_writes_every_table_and_its_codebook(played, tmp_path, capsys):
    url, _ = played
    names = _export(tmp_path, url)
    assert names == sorted([f"demo-{t}.csv" for t in TABLES] + ["demo-codebook.md", "demo-codebook.csv"])
    err = capsys.readouterr().err
    assert f"database: {url} (from --db)" in err and "warning" not in err
    book = _book(tmp_path / "out" / "demo-codebook.csv")
    for table in TABLES:
        with (tmp_path / "out" / f"demo-{table}.csv").open() as f:
            header = next(csv.reader(f))
        assert header == columns(table, ["difficulty", "strategy"])
        missing = [c for c in header if (table, c) not in book]
        assert not missing, (table, missing)
    md = (tmp_path / "out" / "demo-codebook.md").read_text()
    assert "| trials | `q_strategy` |" in md and "How difficult was the task?" in md


def test_trials_table_loads_typed_with_pandas(played, tmp_path):
    url, _ = played
    _export(tmp_path, url)
    out = tmp_path / "out"
    trials = pd.read_csv(out / "demo-trials.csv", parse_dates=["started_at", "finished_at"])
    assert len(trials) == 3 and trials["pid"].eq("P-done").all()  # trials only: practice and the joiner have none
    assert sorted(trials["trial_index"]) == [0, 1, 2]
    for name in ("trial_index", "level", "grid_rows", "grid_cols", "start_row", "start_col", "num_targets", "found",
                 "steps", "shortest", "duration_ms", "first_step_ms", "false_alarms", "revisits", "cells_visited",
                 "passed_over", "blur_ms"):
        assert pd.api.types.is_integer_dtype(trials[name]), (name, trials[name].dtype)
    for name in ("success", "truncated"):
        assert pd.api.types.is_bool_dtype(trials[name]), (name, trials[name].dtype)
    assert pd.api.types.is_float_dtype(trials["spl"]) and trials["spl"].between(0, 1).all()
    for name in ("started_at", "finished_at"):
        assert isinstance(trials[name].dtype, pd.DatetimeTZDtype) and str(trials[name].dt.tz) == "UTC"
    assert (trials["finished_at"] > trials["started_at"]).all() and (trials["duration_ms"] > 0).all()
    assert trials["success"].all() and trials["q_strategy"].eq("blue first, then near").all()
    assert trials["q_difficulty"].eq(2).all()
    with (out / "demo-trials.csv").open() as f:
        cells = [cell for row in csv.reader(f) for cell in row]
    assert not [c for c in cells if c.lstrip().startswith(("[", "{"))]  # no JSON in any cell

    # the derived counts agree with the raw steps and events
    steps = pd.read_csv(out / "demo-steps.csv", parse_dates=["server_ts", "client_time"])
    episodes = pd.read_csv(out / "demo-episodes.csv")
    trial_ids = episodes.loc[episodes["kind"] == "trial", ["episode_id", "index", "start_row", "start_col"]]
    alarms, revisits, cells = {}, {}, {}
    for e in trial_ids.rename(columns={"index": "trial_index"}).itertuples():
        mine = steps[steps["episode_id"] == e.episode_id].sort_values("seq")
        alarms[e.trial_index] = int(((mine["action"] == "INDICATE") & (mine["found_now"] == 0)).sum())
        seen, n = {(e.start_row, e.start_col)}, 0
        for s in mine[mine["action"] != "INDICATE"].itertuples():
            n += (s.row, s.col) in seen
            seen.add((s.row, s.col))
        revisits[e.trial_index] = n
        cells[e.trial_index] = len(seen)
    by_index = trials.set_index("trial_index")
    assert by_index["false_alarms"].to_dict() == alarms and by_index["revisits"].to_dict() == revisits
    assert by_index["cells_visited"].to_dict() == cells
    detoured = by_index.loc[by_index["blur_ms"] > 0]
    assert list(detoured["blur_ms"]) == [500] and (detoured["revisits"] >= 1).all()
    assert isinstance(steps["client_time"].dtype, pd.DatetimeTZDtype)
    assert steps["client_time"].iloc[0] == pd.Timestamp(T0 + 100 * steps["seq"].iloc[0], unit="ms", tz="UTC")

    # every raw table loads too; no timestamp without its zone
    for table in TABLES:
        frame = pd.read_csv(out / f"demo-{table}.csv")
        for c in frame.columns:
            if (table, c) in {(t, col.name) for t, cols in CODEBOOK.items() for col in cols if "datetime" in col.type}:
                values = frame[c].dropna()
                if values.empty:
                    continue
                assert values.str.endswith("+00:00").all(), (table, c)
                pd.to_datetime(values, utc=True)


def test_json_export_and_endpoint(played, tmp_path):
    url, client = played
    _export(tmp_path, url, "--format", "json")
    data = json.loads((tmp_path / "out" / "demo.json").read_text())
    assert set(TABLES) <= set(data)
    known = {(t, c["column"]) for t in TABLES for c in codebook({"difficulty": "", "strategy": ""}, tables=[t])}
    for table in TABLES:
        for row in data[table]:
            assert not [k for k in row if (table, k) not in known], table
    done = next(p for p in data["participants"] if p["pid"] == "P-done")
    assert done["created_at"].endswith("+00:00") and done["q_difficulty"] == "2" and done["answers"]["difficulty"] == "2"

    r = client.get("/api/studies/demo/export", params={"format": "csv", "table": "trials"}, headers=ADMIN)
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/csv")
    assert len(pd.read_csv(io.StringIO(r.text))) == 3
    r = client.get("/api/studies/demo/export", params={"format": "codebook"}, headers=ADMIN)
    assert r.headers["content-type"].startswith("text/markdown") and "## trials" in r.text and "`q_difficulty`" in r.text
    one = client.get("/api/studies/demo/export", params={"format": "codebook", "table": "steps"}, headers=ADMIN).text
    assert "## steps" in one and "## trials" not in one
    assert client.get("/api/studies/demo/export", params={"format": "json", "table": "trials"}, headers=ADMIN).json()["trials"]
    assert client.get("/api/studies/demo/export", params={"format": "codebook"}).status_code == 401
    raw = client.get("/api/studies/demo/export", params={"format": "csv"}, headers=ADMIN).text
    assert raw.startswith("participant_id,pid,")  # participants stay the default CSV table


def _step(seq, action, row, col, found_now=0, client_ts=None):
    return {"episode_id": "e1", "participant_id": "p1", "seq": seq, "action": action, "row": row, "col": col,
            "found_now": found_now, "found": 0, "server_ts": datetime(2025, 1, 1, 12, 0, seq), "client_ts": client_ts}


def test_trial_rows_counts_on_a_hand_made_episode():
    start = datetime(2025, 1, 1, 12, 0, 0)
    steps = [
        _step(1, "INDICATE", 2, 2),             # false alarm at the start
        _step(2, "UP", 1, 2),                   # new
        _step(3, "DOWN", 2, 2),                 # back on the start: revisit
        _step(4, "INDICATE", 2, 2),             # false alarm
        _step(5, "LEFT", 2, 1),                 # new
        _step(6, "RIGHT", 2, 2),                # revisit
        _step(7, "RIGHT", 2, 3, client_ts=T0 + 7000),   # new
        _step(8, "INDICATE", 2, 3, found_now=1),  # a hit
        _step(9, "UP", 1, 3),                   # new
        _step(10, "UP", 0, 3),                  # new
        _step(11, "UP", 0, 3, client_ts=T0 + 11000),  # against the edge: stays on a visited cell, revisit
        _step(12, "INDICATE", 0, 3, found_now=0),  # false alarm
    ]
    steps = list(reversed(steps))  # order comes from seq, not the input
    events = [
        {"participant_id": "p1", "episode_id": "e1", "type": "blur", "client_ts": T0 + 1000},
        {"participant_id": "p1", "episode_id": "e1", "type": "visibility", "client_ts": T0 + 1100, "detail": {"state": "hidden"}},
        {"participant_id": "p1", "episode_id": "e1", "type": "visibility", "client_ts": T0 + 2000, "detail": {"state": "visible"}},
        {"participant_id": "p1", "episode_id": "e1", "type": "focus", "client_ts": T0 + 2100},  # already back
        {"participant_id": "p1", "episode_id": "e2", "type": "blur", "client_ts": T0 + 3000},  # another episode's
        {"participant_id": "p1", "episode_id": "e1", "type": "blur", "client_ts": T0 + 10000},  # never back: to the last step
    ]
    tables = {
        "participants": [{"participant_id": "p1", "pid": "P1", "answers": {"why": "fun", "score": 4},
                          "panel_study": "S1", "flags": ["tab"]}],
        "episodes": [
            {"episode_id": "e0", "participant_id": "p1", "kind": "practice", "index": 0, "env": "gaussian",
             "grid": [10, 10], "start": [0, 0], "level": 3, "created_at": start},
            {"episode_id": "e1", "participant_id": "p1", "kind": "trial", "index": 0, "env": "gaussian", "grid": [5, 6],
             "level": 1000000000, "start": [2, 2], "target_cells": [[2, 3]], "steps": 12, "found": 1, "num_targets": 1,
             "success": True, "truncated": False, "shortest": 2, "spl": 2 / 12, "created_at": start,
             "finished_at": start + timedelta(seconds=12, milliseconds=250)},
        ],
        "steps": steps, "events": events,
    }
    (row,) = trial_rows(tables, ["why", "missing"], include_level=False)
    assert (row["false_alarms"], row["revisits"]) == (3, 3)
    assert (row["cells_visited"], row["passed_over"]) == (6, 0)  # the target at (2, 3) was found on arrival
    tables["episodes"][1]["target_cells"] = [[2, 3], [1, 2]]  # as if (1, 2) had held one: left unfound at step 3
    assert trial_rows(tables, [], include_level=False)[0]["passed_over"] == 1
    tables["episodes"][1]["target_cells"] = None  # an export without target cells cannot tell
    assert trial_rows(tables, [], include_level=False)[0]["passed_over"] is None
    tables["episodes"][1]["target_cells"] = [[2, 3]]
    assert row["blur_ms"] == 1000 + 1000  # blur..visible, then blur..last step's client_ts
    assert row["duration_ms"] == 12250 and row["first_step_ms"] == 1000
    assert (row["grid_rows"], row["grid_cols"], row["start_row"], row["start_col"]) == (5, 6, 2, 2)
    assert row["started_at"] == "2025-01-01T12:00:00.000000+00:00" and row["finished_at"].endswith("+00:00")
    assert row["q_why"] == "fun" and row["q_missing"] is None and "q_score" not in row
    assert "level" not in row and row["panel_study"] == "S1" and row["status"] is None
    assert not [k for k, v in row.items() if isinstance(v, (list, dict))]
    (with_level,) = trial_rows(tables, [], include_level=True)
    assert with_level["level"] == 1000000000
    (practice,) = trial_rows(tables, [], include_level=True, practice=True)
    assert practice["level"] == 3 and practice["steps"] is None and practice["duration_ms"] is None
    text = to_csv("trials", [row])
    assert text.splitlines()[0].split(",") == columns("trials", ["why", "missing"], include_level=False)
    assert ",True,False," in text and ",," in text  # booleans as True/False, missing answers empty


def test_raw_tables_flatten_fixed_shapes():
    naive = datetime(2025, 3, 1, 8, 30)
    participants = to_csv("participants", [{"participant_id": "p", "answers": {"a": "x"}, "created_at": naive,
                                            "trial_order": [5, 6], "flags": ["fast", "tab"]}])
    rows = list(csv.DictReader(io.StringIO(participants)))
    assert rows[0]["q_a"] == "x" and "answers" not in rows[0] and rows[0]["flags"] == "fast;tab"
    assert rows[0]["created_at"] == "2025-03-01T08:30:00.000000+00:00" and rows[0]["trial_order"] == "[5,6]"
    episodes = next(csv.DictReader(io.StringIO(to_csv("episodes", [{"episode_id": "e", "grid": [4, 7], "start": [1, 3]}]))))
    assert (episodes["grid_rows"], episodes["grid_cols"], episodes["start_row"], episodes["start_col"]) == ("4", "7", "1", "3")
    step = next(csv.DictReader(io.StringIO(to_csv("steps", [{"episode_id": "e", "client_ts": T0, "server_ts": naive}]))))
    assert step["client_time"] == "2023-11-14T22:13:20.000000+00:00" and step["server_ts"].endswith("+00:00")
    odd = next(csv.DictReader(io.StringIO(to_csv("events", [{"type": "x", "client_ts": 300.0}]))))
    assert odd["client_time"] == ""  # not epoch ms: no made-up date
    # every codebook type is one the conventions name
    assert {c.type for cols in CODEBOOK.values() for c in cols} <= {
        "string", "integer", "float", "boolean (True/False)", "datetime (ISO 8601, UTC)", "JSON list", "JSON object",
        "list of strings (CSV: joined by ';')", "string or integer, as answered"}
    trial_types = {c.type for c in CODEBOOK["trials"]}
    assert not [t for t in trial_types if t.startswith("JSON") or t.startswith("list")]


def test_cli_uses_vsearch_database_url_and_prints_it(played, monkeypatch, capsys):
    url, _ = played
    monkeypatch.setenv("VSEARCH_DATABASE_URL", url)
    assert vsearch(["study", "list"]) == 0
    out, err = capsys.readouterr()
    assert f"database: {url} (from VSEARCH_DATABASE_URL)" in err
    assert out.splitlines()[1].split()[:2] == ["demo", "2"]


def test_cli_default_database_missing_is_an_error_and_not_created(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv("VSEARCH_DATABASE_URL", raising=False)
    for argv in (["study", "list"], ["study", "export", "demo", "--out", "out"]):
        assert vsearch(argv) == 2
        err = capsys.readouterr().err
        assert "database: sqlite:///./vsearch.db (default; set VSEARCH_DATABASE_URL or --db" in err
        assert "no database file ./vsearch.db" in err
    assert list(tmp_path.iterdir()) == []


def test_cli_export_of_an_unknown_slug_fails_and_writes_nothing(played, tmp_path, capsys):
    url, _ = played
    out = tmp_path / "out"
    assert vsearch(["study", "export", "nope", "--db", url, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert err == f"vsearch study: error: no study 'nope' in {url}; it has demo"
    assert not out.exists()
    missing = tmp_path / "missing.db"
    assert vsearch(["study", "export", "demo", "--db", f"sqlite:///{missing}", "--out", str(out)]) == 2
    assert "no database file" in capsys.readouterr().err and not missing.exists() and not out.exists()


def test_cli_export_of_a_study_without_participants_warns(tmp_path, capsys):
    url = f"sqlite:///{tmp_path / 'fresh.db'}"
    protocol = tmp_path / "empty.toml"
    protocol.write_text(MINIMAL)
    assert vsearch(["study", "create", str(protocol), "--db", url]) == 0
    assert capsys.readouterr().out.startswith("created study 'empty': 0 practice, 4 trials;")
    # a protocol that asks for a count of private trials reports the count drawn, not the 0 it listed
    from studies import PROTOCOLS_DIR

    assert vsearch(["study", "create", str(PROTOCOLS_DIR / "terrain-baseline.toml"), "--db", url]) == 0
    assert capsys.readouterr().out.startswith("created study 'terrain-baseline': 2 practice, 20 trials;")
    assert vsearch(["study", "export", "empty", "--db", url, "--out", str(tmp_path / "out")]) == 0
    out, err = capsys.readouterr()
    assert f"warning: study 'empty' has no participants yet in {url}" in err
    assert len(out.split()) == 7
    trials = pd.read_csv(tmp_path / "out" / "empty-trials.csv")
    assert trials.empty and list(trials.columns) == columns("trials")
