"""The shipped policies' bar verdicts: compare reports read back into Table 4.1 and /api/results."""

import json
import subprocess
import sys

import pytest

from vsearch_core.experiments import verdicts
from vsearch_core.experiments.verdicts import bars_markdown, load_bar_verdicts


@pytest.fixture(scope="module")
def reports(tmp_path_factory):
    """Two real `vsearch compare` reports: exhaustive against greedy on 6 test and 6 fresh levels."""
    out = tmp_path_factory.mktemp("verdicts")
    for block, levels in (("test", "1000000000:6"), ("fresh", "3000000000:6")):
        done = subprocess.run([sys.executable, "-m", "vsearch_core.cli", "compare", "--env", "gaussian", "--agents",
                               "exhaustive", "greedy", "--levels", levels, "--runs", "1", "--resamples", "1000",
                               "--out", str(out / f"gaussian_exhaustive_{block}.json"), "--quiet"],
                              capture_output=True, text=True, timeout=300)
        assert done.returncode == 0, done.stderr
    (out / "gaussian_spatial_test.json.tmp").write_text("{")  # a report being written is not read
    (out / "camera_spatial_test.json").write_text("{}")  # nor one that is not a compare report
    return out


def test_reports_are_read_back_in_block_order(reports):
    entries = load_bar_verdicts(reports)
    assert [(e["agent"], e["block"]) for e in entries] == [("exhaustive", "test"), ("exhaustive", "fresh")]
    for e in entries:
        report = json.loads((reports / f"gaussian_exhaustive_{e['block']}.json").read_text())
        assert e["bar"] == "greedy" and e["runs"] == 1 and e["seeds"] == 1
        for m in ("length", "spl", "success"):
            cell = e["metrics"][m]
            assert cell["difference"] == pytest.approx(report["metrics"][m]["difference"])
            low, high = cell["ci95"]
            assert low <= cell["difference"] <= high
            assert cell["verdict"] == report["metrics"][m]["verdict"]
    # exhaustive sweeps the grid once; greedy wanders: its length is longer on these levels
    assert entries[0]["metrics"]["length"]["a"] < entries[0]["metrics"]["length"]["b"]


def test_the_bar_section_shows_each_interval(reports):
    entries = load_bar_verdicts(reports)
    text = bars_markdown(entries)
    assert "## The agents against their bars (paired, 95 % CI)" in text
    rows = [line for line in text.splitlines() if line.startswith("| gaussian | exhaustive | greedy |")]
    assert len(rows) == 2 and rows[0].split(" | ")[3].startswith("test: 6 levels from 1,000,000,000")
    length = entries[0]["metrics"]["length"]
    assert f"{length['difference']:+.1f} [{length['ci95'][0]:+.1f}, {length['ci95'][1]:+.1f}] {length['verdict']}" in rows[0]
    assert bars_markdown([]) == ""


def test_api_results_lists_the_bars(reports, monkeypatch, tmp_path):
    from fastapi.testclient import TestClient

    from server.api.main import create_app
    from server.core.settings import Settings

    monkeypatch.setattr(verdicts, "VERDICTS_DIR", reports)
    app = create_app(Settings(database_url=f"sqlite:///{tmp_path / 'test.db'}", admin_token="t" * 24, runs_dir=tmp_path / "runs"))
    with TestClient(app) as client:
        bars = client.get("/api/results").json()["bars"]
    assert [(b["env"], b["agent"], b["bar"], b["block"]) for b in bars] == [
        ("gaussian", "exhaustive", "greedy", "test"), ("gaussian", "exhaustive", "greedy", "fresh")]
    assert set(bars[0]["metrics"]) == {"length", "spl", "success"}
