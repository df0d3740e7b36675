"""Issue 7: reproduce table / figures and a Ray sweep, at toy budgets through the real CLI."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from plots import check_figure

from vsearch_core.agents.checkpoint import load_checkpoint
from vsearch_core.experiments.table import compare, planned_rows
from vsearch_core.thesis import TABLE_4_1


def run_cli(*args, timeout=600):
    return subprocess.run([sys.executable, "-m", "vsearch_core.cli", *args], capture_output=True, text=True, timeout=timeout)


def test_reproduce_table_tiny_has_every_baseline_row(tmp_path):
    out = run_cli("reproduce", "table", "--episodes", "2", "--runs", "1", "--agents", "random", "greedy", "exhaustive",
                  "--out", str(tmp_path), "--quiet")
    assert out.returncode == 0, out.stderr
    data = json.loads((tmp_path / "table-4-1.json").read_text())
    got = {(r["env"], r["agent"]) for r in data["rows"]}
    assert got == {(e, a) for e in ("gaussian", "terrain", "camera") for a in ("random", "greedy", "exhaustive")}
    for row in data["rows"]:
        assert row["spl"]["thesis"]["mean"] == TABLE_4_1[row["env"]][row["agent"]][0]
        assert row["spl"]["diff"] == pytest.approx(row["spl"]["ours"]["mean"] - row["spl"]["thesis"]["mean"])
    assert "| camera | exhaustive |" in (tmp_path / "table-4-1.md").read_text()
    # a second run reuses the finished evaluations instead of recomputing them: a cached number
    # that no evaluation could produce comes back in the table
    cached = sorted((tmp_path / "evaluations").iterdir())
    assert len(cached) == 9
    marked = next(p for p in cached if "greedy" in p.name and "gaussian" in p.name)
    summary = json.loads(marked.read_text())
    summary["spl"]["mean"] = 0.123456
    marked.write_text(json.dumps(summary))
    again = run_cli("reproduce", "table", "--episodes", "2", "--runs", "1", "--agents", "random", "greedy", "exhaustive",
                    "--out", str(tmp_path), "--quiet")
    assert again.returncode == 0, again.stderr
    rows = {(r["env"], r["agent"]): r for r in json.loads((tmp_path / "table-4-1.json").read_text())["rows"]}
    assert rows[("gaussian", "greedy")]["spl"]["ours"]["mean"] == 0.123456
    assert sorted((tmp_path / "evaluations").iterdir()) == cached  # nothing new was evaluated


def test_planned_rows_include_handcrafted_on_gaussian_only():
    rows = planned_rows()
    assert ("gaussian", "handcrafted") in rows and ("terrain", "handcrafted") not in rows
    assert ("camera", "spatial") in rows


def test_compare_uses_thesis_steps_for_the_length_tolerance():
    ours = {"spl": {"mean": 0.21, "std": 0}, "success": {"mean": 1.0, "std": 0}, "length": {"mean": 82.37 * 0.905, "std": 0}}
    assert compare(ours, "gaussian", "exhaustive")["within_tolerance"] is True
    ours["length"]["mean"] = 82.37 * 0.85
    assert compare(ours, "gaussian", "exhaustive")["within_tolerance"] is False


def test_reproduce_figures_writes_pngs(tmp_path):
    out = run_cli("reproduce", "figures", "--out", str(tmp_path))
    assert out.returncode == 0, out.stderr
    pngs = list(tmp_path.glob("*.png"))
    assert (tmp_path / "appendix-b-search-paths.png") in pngs and len(pngs) >= 5
    for png in pngs:  # each decodes and has something drawn on it
        check_figure(png)


def test_reproduce_figures_rejects_non_run_dirs(tmp_path):
    out = run_cli("reproduce", "figures", "--out", str(tmp_path), "--run-dirs", str(tmp_path / "nope"))
    assert out.returncode == 2 and "progress.csv" in out.stderr


TINY_RECIPE = """
[config]
agent = "temporal"
num_envs = 1
num_steps = 128
num_minibatches = 1
learning_rate = 1e-3

[departures]
num_envs = "a toy sweep"
"""


@pytest.mark.slow
def test_scaling_sweep_on_local_ray_trains_from_a_recipe_resumes_and_plots_fig_4_1(tmp_path):
    recipe = tmp_path / "tiny.toml"
    recipe.write_text(TINY_RECIPE)
    sweep = tmp_path / "sweep"
    args = ["experiment", "scaling", "--seeds", "1", "--steps", "512", "--grids", "5", "6", "--agents", "temporal",
            "--recipe", f"temporal={recipe}", "--checkpoint-every", "1", "--heldout-every", "256",
            "--heldout-episodes", "2", "--out", str(sweep)]
    out = run_cli(*args)
    assert out.returncode == 0, out.stderr
    trials = sorted(p for p in sweep.iterdir() if p.is_dir())
    assert [t.name for t in trials] == ["gaussian-temporal-g5-nall-s1", "gaussian-temporal-g6-nall-s1"]
    # the trials trained at this process's priority, not at Ray's default nice 15 for its workers
    assert [r["niceness"] for r in json.loads((sweep / "sweep.json").read_text())] == [os.nice(0)] * 2
    for t, grid in zip(trials, (5, 6)):
        config = json.loads((t / "config.json").read_text())
        # the recipe's settings, the sweep's cell and budget, the held-out cadence
        assert (config["recipe"], config["learning_rate"], config["num_envs"]) == (str(recipe), 1e-3, 1)
        assert (config["grid"], config["total_timesteps"], config["validate_every"]) == (grid, 512, 256)
        assert (t / "agent.pt").is_file()
        assert len((t / "progress.csv").read_text().splitlines()) == 1 + 4  # header + 512 / (1*128) iterations
        held_out = (t / "validation.csv").read_text().splitlines()  # the live agent at 256 and 512 steps
        assert [row.split(",")[0] for row in held_out[1:]] == ["256", "512"]
    # simulate an interruption of the first trial after its last checkpoint
    (trials[0] / "agent.pt").unlink()
    (trials[0] / "result.json").unlink()
    out = run_cli(*args)
    assert out.returncode == 0, out.stderr
    results = {r["trial"]: r["status"] for r in json.loads((sweep / "sweep.json").read_text())}
    assert results == {trials[0].name: "resumed", trials[1].name: "done-before"}

    out = run_cli("experiment", "plot", str(sweep), "--out", str(tmp_path / "figs"), "--smooth-steps", "0")
    assert out.returncode == 0, out.stderr
    assert sorted(p.name for p in (tmp_path / "figs").iterdir()) == ["figure-4-1.json", "figure-4-1.png"]
    check_figure(tmp_path / "figs" / "figure-4-1.png", colours=("blue",))  # the temporal agent's curves
    summary = json.loads((tmp_path / "figs" / "figure-4-1.json").read_text())
    assert summary["budget"] == {"steps_per_trial": [512], "seeds_per_cell": [1],
                                 "thesis": {"steps_per_trial": 25_000_000, "seeds_per_cell": 4}}
    assert [(c["cell"], c["agent"], c["steps_done"]) for c in summary["cells"]] == [(5, "temporal", [512]), (6, "temporal", [512])]
    assert "experiment plot" in summary["generated_by"]


@pytest.mark.slow
def test_sigterm_to_a_sweep_checkpoints_its_running_trial_and_starts_no_other(tmp_path):
    """The end of a piece: the sweep's driver is told to stop; the trial it runs checkpoints and
    returns (the trainer's StopFlag gets Ray's interrupt), the queued one never starts."""
    recipe = tmp_path / "tiny.toml"
    recipe.write_text(TINY_RECIPE)
    sweep = tmp_path / "sweep"
    # checkpoints only when stopped: the one cadence left is 5 minutes, longer than this test
    args = ["experiment", "scaling", "--seeds", "1", "--steps", "10000000", "--grids", "5", "6", "--agents", "temporal",
            "--recipe", f"temporal={recipe}", "--checkpoint-every", "1000000", "--heldout-every", "10000000",
            "--heldout-episodes", "1", "--parallel", "1", "--out", str(sweep)]
    driver = subprocess.Popen([sys.executable, "-m", "vsearch_core.cli", *args], stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 300
        logs = []
        while time.monotonic() < deadline and driver.poll() is None:
            logs = [p for p in sweep.glob("*/progress.csv") if len(p.read_text().splitlines()) >= 3]
            if logs:
                break
            time.sleep(0.5)
        assert logs, "no trial trained two iterations within 300 s"
        driver.send_signal(signal.SIGTERM)
        _, err = driver.communicate(timeout=180)
    finally:
        if driver.poll() is None:
            driver.kill()
    assert driver.returncode == 0, err
    (running,) = [p.parent for p in logs]
    steps = [int(row.split(",")[0]) for row in (running / "progress.csv").read_text().splitlines()[1:]]
    # written at the stop, from the last iteration's state, and the budget is not reached
    assert load_checkpoint(running / "checkpoint.pt")["global_step"] == steps[-1]
    assert not (running / "result.json").exists()
    others = [p for p in sweep.iterdir() if p.is_dir() and p != running]
    assert all(not (p / "checkpoint.pt").exists() for p in others)
    statuses = {r["trial"]: r["status"] for r in json.loads((sweep / "sweep.json").read_text())}
    assert statuses[running.name] == "interrupted"
    assert sorted(statuses.values()) == ["interrupted", "not started"]


def test_sweep_recipes_are_checked_before_any_trial_starts(tmp_path):
    recipe = tmp_path / "tiny.toml"
    recipe.write_text(TINY_RECIPE)
    base = ["experiment", "scaling", "--steps", "512", "--out", str(tmp_path / "never")]
    for bad, says in ((["--recipe", "temporal"], "AGENT=FILE"), (["--recipe", f"spatial={recipe}"], "not spatial"),
                      (["--recipe", f"temporal={tmp_path / 'none.toml'}"], "cannot read the recipe"),
                      (["--recipe", f"temporal={recipe}", "--recipe", f"temporal={recipe}"], "twice"),
                      (["--heldout-every", "0"], "at least 1")):
        out = run_cli(*base, *bad)
        assert out.returncode == 2 and says in out.stderr, (bad, out.stderr)
    assert not (tmp_path / "never").exists()


# --- issue 16: standard errors over levels, verdicts, --levels, --reference-camera-heights ---------------


def test_reproduce_table_reports_standard_errors_and_verdicts(tmp_path):
    out = run_cli("reproduce", "table", "--levels", "4", "--runs", "2", "--envs", "gaussian", "--agents", "greedy",
                  "--out", str(tmp_path), "--quiet")
    assert out.returncode == 0, out.stderr
    data = json.loads((tmp_path / "table-4-1.json").read_text())
    assert data["levels"] == data["episodes"] == 4 and data["runs"] == 2
    (row,) = data["rows"]
    for m in ("spl", "success", "length"):
        ours = row[m]["ours"]
        assert ours["n_levels"] == 4 and ours["se"] is not None and ours["se"] >= 0
        assert row[m]["verdict"] in ("within", "uncertain", "outside")
        assert row[m]["uncertainty"] >= ours["se"]
    assert row["verdict"] in ("within", "uncertain", "outside")
    md = (tmp_path / "table-4-1.md").read_text()
    assert "4 test levels × 2 runs" in md and "standard error over levels" in md
    assert f"[{row['spl']['ours']['se']:.2f}]" in md


def test_judge_cell_within_uncertain_outside():
    from vsearch_core.experiments.table import judge_cell

    thesis = {"mean": 0.22, "std": 0.0}
    ours = {"mean": 0.25, "std": 0.0, "se": 0.01, "sd_levels": 0.1}  # Δ 0.03 < tolerance 0.04
    assert judge_cell("spl", "terrain", ours, thesis)["verdict"] == "within"
    ours = {**ours, "mean": 0.27}  # 0.01 past the tolerance; u = hypot(0.01, 0.1/10) ≈ 0.014
    cell = judge_cell("spl", "terrain", ours, thesis)
    assert cell["verdict"] == "uncertain" and cell["uncertainty"] == pytest.approx(2**0.5 * 0.01)
    assert judge_cell("spl", "terrain", {**ours, "mean": 0.30}, thesis)["verdict"] == "outside"
    # length is judged against the thesis's steps (its printed length - 1), 10 % on terrain, and Δ is
    # taken against the same steps
    from vsearch_core.thesis import thesis_row

    steps = thesis_row("terrain", "exhaustive")["length"]
    assert steps["mean"] == pytest.approx(83.11) and steps["printed"] == 84.11
    cell = judge_cell("length", "terrain", {"mean": 70.0, "std": 0.2, "se": 0.05, "sd_levels": 0.5}, steps)
    assert cell["tolerance"] == pytest.approx(8.311) and cell["verdict"] == "outside"
    assert cell["diff"] == pytest.approx(70.0 - 83.11)
    # an old cached evaluation without per-level figures is judged on the tolerance alone
    assert judge_cell("spl", "terrain", {"mean": 0.27, "std": 0.0}, thesis)["verdict"] == "outside"


def test_reference_camera_heights_needs_the_camera_env(tmp_path):
    out = run_cli("reproduce", "table", "--levels", "1", "--runs", "1", "--envs", "gaussian", "--agents", "random",
                  "--reference-camera-heights", "--out", str(tmp_path), "--quiet")
    assert out.returncode == 2 and "camera" in out.stderr
    out = run_cli("evaluate", "--env", "terrain", "--agent", "random", "--episodes", "1", "--runs", "1",
                  "--reference-camera-heights", "--quiet")
    assert out.returncode == 2 and "camera env only" in out.stderr


@pytest.mark.parametrize("name", ["table-4-1", "table-4-1-300-levels"])
def test_every_length_delta_is_against_the_thesis_steps_shown_beside_it(name):
    """One length convention: the committed tables show the thesis's length − 1 and take Δ from that column."""
    results = Path(__file__).resolve().parents[1] / "vsearch_core/experiments/results"
    table = json.loads((results / f"{name}.json").read_text())
    md_rows = {}
    for line in (results / f"{name}.md").read_text().splitlines():
        cells = [c.strip() for c in line.strip("|").split("|")]
        if len(cells) == 13 and cells[0] in TABLE_4_1:
            md_rows[cells[0], cells[1]] = cells
    assert len(md_rows) == len(table["rows"]) >= 10
    for row in table["rows"]:
        cell = row["length"]
        printed = TABLE_4_1[row["env"]][row["agent"]][4]
        assert cell["thesis"]["mean"] == pytest.approx(printed - 1)
        assert cell["diff"] == pytest.approx(cell["ours"]["mean"] - (printed - 1))
        ours_md, thesis_md, delta_md = md_rows[row["env"], row["agent"]][8:11]
        assert float(thesis_md.split(" ± ")[0]) == pytest.approx(printed - 1, abs=0.051)
        assert float(delta_md.split()[0]) == pytest.approx(float(ours_md.split(" ± ")[0]) - float(thesis_md.split(" ± ")[0]), abs=0.11)


def test_rejudge_keeps_what_was_measured_and_the_rows_own_notes(tmp_path):
    from vsearch_core.experiments.table import rejudge

    src = Path(__file__).resolve().parents[1] / "vsearch_core/experiments/results/table-4-1.json"
    table = json.loads(src.read_text())
    for row in table["rows"]:  # as an older judge wrote them: Δ against the printed length
        row["length"]["diff"] = row["length"]["ours"]["mean"] - row["length"]["thesis"]["mean"] - 1
    copy = tmp_path / "table-4-1.json"
    copy.write_text(json.dumps(table))
    rows = rejudge(copy)
    for old, new in zip(table["rows"], rows, strict=True):
        assert new["length"]["ours"] == old["length"]["ours"] and new["verdict"] == old["verdict"]
        assert new["note"] == old["note"]
        assert new["length"]["diff"] == pytest.approx(new["length"]["ours"]["mean"] - new["length"]["thesis"]["mean"])
    assert "| length thesis − 1 |" in copy.with_suffix(".md").read_text()
