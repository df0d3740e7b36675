"""The campaign tools: status, the figure beside the reference run, and shipping on validation."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from plots import TAB, blend_mask_of, check_figure

from vsearch_core.agents.checkpoint import load_checkpoint
from vsearch_core.agents.ppo import PPOConfig, train
from vsearch_core.cli import main
from vsearch_core.envs.specs import SpecError
from vsearch_core.research.campaign import plot_run, reference_curve, run_status, ship


def test_reference_curves_ship_with_the_package():
    ref = reference_curve("gaussian", "spatial")
    assert ref["step"].size > 50 and (ref["length_min"] <= ref["length_mean"]).all()
    # the thesis's text: the spatial agent's training length is about 232 at 2.5M steps and 62 at 25M
    at = lambda step: ref["length_mean"][abs(ref["step"] - step).argmin()]  # noqa: E731
    assert 180 < at(2.5e6) < 280 and 55 < at(25e6) < 80


def test_status_plot_and_ship(tmp_path, capsys):
    run = tmp_path / "gaussian_temporal_s2"
    config = PPOConfig(env="gaussian", agent="temporal", num_envs=4, num_steps=8, num_minibatches=2, update_epochs=1,
                       total_timesteps=64, seed=2, validate_every=32, validation_episodes=2)
    train(config, run)
    status = run_status(run)
    assert status.global_step == 64 and status.seed == 2 and status.best and status.validation
    assert main(["campaign", "status", str(run)]) == 0
    out = capsys.readouterr().out
    assert "gaussian_temporal_s2" in out and "greedy" in out
    assert 0 <= status.validation["health_saturation"] <= 1  # the trainer logs the memory's health with each score
    assert "flat" in out and f"{status.validation['health_saturation']:.0%}" in out

    # an 11x4 inch figure at 110 dpi: the reference run in grey, the validation scores (sampled orange,
    # argmax green) as marked points
    check_figure(plot_run(run, tmp_path / "fig.png"), size=(11, 4), dpi=110, colours=("gray", "orange", "green"),
                 min_pixels=20)

    shipped = tmp_path / "shipped"
    shipped.mkdir()
    table = tmp_path / "table-4-1.json"
    table.write_text(json.dumps({"levels": 2, "runs": 1, "rows": [{"env": "gaussian", "agent": "temporal", "note": "old"}]}))
    first = ship(run, shipped_dir=shipped, episodes=2, runs=1, table_json=table)
    assert first["shipped"] and (shipped / "gaussian_temporal.pt").is_file()
    assert load_checkpoint(shipped / "gaussian_temporal.pt")["state_dict"]["actor.weight"].dtype.is_floating_point
    metrics = json.loads((shipped / "metrics.json").read_text())["gaussian_temporal"]
    assert metrics["test"]["episodes"] == 2 and metrics["test_argmax"]["runs"] == 1 and metrics["env_steps"] <= 64
    assert "validation levels" in metrics["chosen_on"]
    assert 0 < metrics["wall_seconds"] and "warm_start" not in metrics  # its own training time, nothing behind it
    assert "gaussian_temporal" in (shipped / "README.md").read_text()
    assert (shipped / "curves_gaussian_temporal.png").is_file()
    # the row in Table 4.1 is replaced in place, with the standard error over levels and where it came from
    (row,) = json.loads(table.read_text())["rows"]
    assert row["length"]["ours"]["n_levels"] <= 2 and row["spl"]["ours"]["se"] is not None
    assert row["note"].startswith("campaign policy campaign/gaussian_temporal_s2 at ") and "validation" in row["note"]
    assert "| gaussian | temporal |" in table.with_suffix(".md").read_text()
    # the same weights again do not beat themselves on validation, so nothing is replaced
    again = ship(run, shipped_dir=shipped, episodes=2, runs=1)
    assert again["shipped"] is False and "validation SPL" in again["reason"]


def _tiny_spatial_run(tmp_path):
    """A 64-step gaussian spatial run with the thesis's read, and an empty shipped folder."""
    run = tmp_path / "gaussian_spatial_s1"
    train(PPOConfig(env="gaussian", agent="spatial", num_envs=4, num_steps=8, num_minibatches=2, update_epochs=1,
                    total_timesteps=64, seed=1, validate_every=32, validation_episodes=2, read_position=False), run)
    shipped = tmp_path / "shipped"
    shipped.mkdir()
    return run, shipped


def test_ship_rescores_candidates_on_more_validation_levels(tmp_path, capsys):
    run, shipped = _tiny_spatial_run(tmp_path)
    # the position plane is an addition to the thesis's read: such a run never ships as the thesis's row
    off = tmp_path / "gaussian_spatial_s9"
    train(PPOConfig(env="gaussian", agent="spatial", num_envs=4, num_steps=8, num_minibatches=2, update_epochs=1,
                    total_timesteps=32, seed=9, validate_every=32, validation_episodes=2, read_position=True), off)
    with pytest.raises(SpecError, match="read_position true"):
        ship(off, shipped_dir=shipped, episodes=2, runs=1)
    assert not (shipped / "gaussian_spatial.pt").exists()
    first = ship(run, shipped_dir=shipped, episodes=2, runs=1, candidates=["best.pt", "checkpoint.pt"], validation_episodes=3)
    scores = first["validation_candidates"]
    assert first["shipped"] and set(scores) == {"best.pt", "checkpoint.pt"}
    chosen = max(scores, key=lambda name: scores[name]["spl"])
    assert first["chosen_by"] == "spl" and set(scores[chosen]) == {"spl", "success", "length"}
    assert first["chosen_on"].startswith(f"validation levels 999000000..999000002, sampled SPL {scores[chosen]['spl']:.3f} ({chosen}")
    assert first["env_steps"] == load_checkpoint(run / chosen)["global_step"]
    # the shipped weights are scored on the same levels, so they do not beat themselves
    again = ship(run, shipped_dir=shipped, episodes=2, runs=1, candidates=[chosen], validation_episodes=3)
    assert again["shipped"] is False and "validation SPL" in again["reason"]
    # the CLI refuses what cannot be a candidate before any work starts
    for bad, message in ((["--candidates", "nothing.pt"], "not nothing.pt"),
                         (["--candidates", "../best.pt"], "names of files in"),
                         (["--validation-episodes", "300"], "rescores --candidates"),
                         (["--by", "length"], "--by length scores files afresh")):
        assert main(["campaign", "ship", str(run), "--no-table", *bad]) == 2
        assert message in capsys.readouterr().err
    (run / "junk.pt").write_bytes(b"not a checkpoint")
    assert main(["campaign", "ship", str(run), "--no-table", "--candidates", "junk.pt"]) == 2
    assert "corrupt" in capsys.readouterr().err


def test_ship_by_length_takes_the_shortest_weights_with_the_bars_success(tmp_path, monkeypatch):
    import vsearch_core.research.campaign as campaign

    run, shipped = _tiny_spatial_run(tmp_path)
    # two minute-old policies are far from the bar: fix their validation scores, and the shipped
    # file's (gaussian_spatial.pt) to those of the weights it was exported from, checkpoint.pt
    fixed = {"best.pt": {"spl": 0.50, "success": 0.90, "length": 40.0},
             "checkpoint.pt": {"spl": 0.10, "success": 0.99, "length": 70.0}}
    fixed["gaussian_spatial.pt"] = fixed["checkpoint.pt"]
    monkeypatch.setattr(campaign, "validation_score", lambda spec, path, levels: fixed[path.name])
    # by SPL best.pt wins (0.50); by length it fails the success bar (0.90) and checkpoint.pt ships
    first = ship(run, shipped_dir=shipped, episodes=2, runs=1, candidates=["best.pt", "checkpoint.pt"],
                 validation_episodes=3, by="length")
    assert first["shipped"] and first["chosen_by"] == "length"
    assert first["env_steps"] == load_checkpoint(run / "checkpoint.pt")["global_step"]
    assert "sampled length 70.0 at success 0.990 (checkpoint.pt" in first["chosen_on"]
    by_spl = tmp_path / "by_spl"
    by_spl.mkdir()
    assert "sampled SPL 0.500 (best.pt" in ship(run, shipped_dir=by_spl, episodes=2, runs=1,
                                                 candidates=["best.pt", "checkpoint.pt"], validation_episodes=3)["chosen_on"]
    # the shipped weights are set against the candidates by length too, so they do not beat themselves
    again = ship(run, shipped_dir=shipped, episodes=2, runs=1, candidates=["checkpoint.pt"], validation_episodes=3, by="length")
    assert again["shipped"] is False and "validation length 70.0" in again["reason"]
    # no candidate with the bar's success: nothing ships, and the reason says why
    none = ship(run, shipped_dir=shipped, episodes=2, runs=1, candidates=["best.pt"], validation_episodes=3, by="length")
    assert none["shipped"] is False and "no candidate reaches success 0.98" in none["reason"]
    with pytest.raises(SpecError, match="--candidates"):
        ship(run, shipped_dir=shipped, episodes=2, runs=1, by="length")


def test_agents_export_writes_a_small_playing_copy(tmp_path, capsys):
    run = tmp_path / "run"
    train(PPOConfig(env="gaussian", agent="spatial", num_envs=4, num_steps=8, num_minibatches=2, update_epochs=1,
                    total_timesteps=32, seed=1), run)
    out = tmp_path / "policy.pt"
    assert main(["agents", "export", str(run / "checkpoint.pt"), "--out", str(out)]) == 0
    info = json.loads(capsys.readouterr().out)
    small = load_checkpoint(out)
    assert "training" not in small and info["bytes"] < info["from_bytes"] and info["kind"] == "spatial"
    assert small["state_dict"]["actor.weight"].dtype.__str__() == "torch.float16"
    from vsearch_core.envs.specs import make_spec
    from vsearch_core.evaluation import evaluate
    from vsearch_core.policies import make_policy

    assert evaluate(make_spec("gaussian"), make_policy(str(out), make_spec("gaussian")), episodes=1, runs=1).summary()["episodes"] == 1
    (tmp_path / "junk.pt").write_bytes(b"not a checkpoint")
    assert main(["agents", "export", str(tmp_path / "junk.pt"), "--out", str(tmp_path / "x.pt")]) == 2
    assert main(["agents", "export", str(out), "--out", str(out)]) == 2
    assert not (tmp_path / "x.pt").exists()


def test_table_note_names_a_warm_start():
    from vsearch_core.research.campaign import _table_note

    entry = {"run": "campaign/terrain_temporal_s2", "env_steps": 6_496_256,
             "warm_start": {"from": "campaign/terrain_temporal_s1/best.pt", "env_steps_before": 3_088_384}}
    assert _table_note(entry) == (
        "campaign policy campaign/terrain_temporal_s2 (warm-started from terrain_temporal_s1's best at 3,088,384) "
        "at 3,407,872 of its own env steps (6,496,256 in all), chosen on validation levels; measured by vsearch campaign ship")


def test_warm_start_chain_counts_every_run_behind_a_start(tmp_path):
    from vsearch_core.agents.actor_critic import make_agent
    from vsearch_core.agents.checkpoint import save_checkpoint
    from vsearch_core.research.campaign import _table_note, warm_start_chain

    agent = make_agent("temporal", (10, 10))
    s1 = save_checkpoint(tmp_path / "t_s1" / "best.pt", agent, env="terrain", train_levels=None, global_step=300,
                         config={"env": "terrain", "agent": "temporal", "seed": 1, "init_from": None})
    # s3 starts from a frozen copy of s2's checkpoint, and s2 itself started from s1's best
    frozen = save_checkpoint(tmp_path / "t_s3" / "init.pt", agent, env="terrain", train_levels=None, global_step=50,
                             config={"env": "terrain", "agent": "temporal", "seed": 2, "init_from": str(s1)})
    chain = warm_start_chain(str(frozen))
    assert [(link["run"], link["env_steps"]) for link in chain] == [("terrain_temporal_s2", 50), ("terrain_temporal_s1", 300)]
    entry = {"run": "campaign/terrain_temporal_s3", "env_steps": 360,
             "warm_start": {"from": str(frozen), "env_steps_before": 350, "chain": chain}}
    assert _table_note(entry).startswith(
        "campaign policy campaign/terrain_temporal_s3 (warm-started from terrain_temporal_s2 at 50 of its own steps, "
        "itself warm-started from terrain_temporal_s1's best at 300) at 10 of its own env steps (360 in all)")
    # a loop or a missing file ends the chain instead of hanging or raising
    loop = save_checkpoint(tmp_path / "loop.pt", agent, env="terrain", train_levels=None, global_step=7,
                           config={"env": "terrain", "agent": "temporal", "seed": 9, "init_from": str(tmp_path / "loop.pt")})
    assert [link["env_steps"] for link in warm_start_chain(str(loop))] == [7]
    assert warm_start_chain(str(tmp_path / "missing.pt")) == [] and warm_start_chain(None) == []


def test_a_warm_start_chain_counts_its_wall_time_from_each_runs_log(tmp_path):
    from vsearch_core.agents.actor_critic import make_agent
    from vsearch_core.agents.checkpoint import save_checkpoint
    from vsearch_core.research.campaign import wall_seconds_before, warm_start_chain

    agent = make_agent("temporal", (10, 10))
    best = save_checkpoint(tmp_path / "terrain_temporal_s1" / "best.pt", agent, env="terrain", train_levels=None,
                           global_step=300, config={"env": "terrain", "agent": "temporal", "seed": 1})
    frozen = save_checkpoint(tmp_path / "terrain_temporal_s3" / "init.pt", agent, env="terrain", train_levels=None,
                             global_step=50, config={"env": "terrain", "agent": "temporal", "seed": 2, "init_from": str(best)})
    (tmp_path / "terrain_temporal_s2").mkdir()
    (tmp_path / "terrain_temporal_s2" / "progress.csv").write_text("global_step,wall_s\n25,10.0\n50,20.5\n75,30.0\n")
    chain = warm_start_chain(str(frozen))
    assert [link["wall_seconds"] for link in chain] == [20.5, None]  # s1's log is missing
    assert wall_seconds_before(chain) is None  # a partial sum would pass for the whole
    (tmp_path / "terrain_temporal_s1" / "progress.csv").write_text("global_step,wall_s\n200,100.0\n400,200.0\n")
    chain = warm_start_chain(str(frozen))
    assert [link["wall_seconds"] for link in chain] == [20.5, 100.0]  # the last row at or before the link's step
    assert wall_seconds_before(chain) == 120.5


def test_campaign_ship_cli_refuses_a_run_without_best(tmp_path, capsys):
    assert main(["campaign", "ship", str(tmp_path)]) == 2
    assert "no best.pt" in capsys.readouterr().err
    assert main(["campaign", "ship", str(tmp_path), "--runs", "0"]) == 2


def test_ships_at_once_take_turns_on_the_shared_files(tmp_path):
    import threading

    from vsearch_core.research.campaign import _exclusive

    entered, same = threading.Event(), threading.Event()

    def second_ship():
        with _exclusive(tmp_path):
            entered.set()

    def same_policy():
        with _exclusive(tmp_path, "terrain_spatial"):
            same.set()

    with _exclusive(tmp_path):
        other = threading.Thread(target=second_ship)
        other.start()
        assert not entered.wait(0.3)  # blocked while the first holds the lock
    other.join(5)
    assert entered.is_set()
    # a ship holds its policy's lock throughout; another policy's ship is not held up by it
    with _exclusive(tmp_path, "terrain_spatial"):
        with _exclusive(tmp_path, "terrain_temporal"), _exclusive(tmp_path):
            pass
        other = threading.Thread(target=same_policy)
        other.start()
        assert not same.wait(0.3)
    other.join(5)
    assert same.is_set()


def _fake_run(path, steps, **config):
    """A run directory with just what `run_status` reads."""
    path.mkdir()
    (path / "config.json").write_text(json.dumps({"env": "terrain", "agent": "spatial", "seed": 1, **config}))
    rows = "".join(f"{s},{i + 1},{10.0 * (i + 1)},5,0.0,{600 - i},0.9\n" for i, s in enumerate(steps))
    (path / "progress.csv").write_text("global_step,iteration,wall_s,episodes,episode_return,episode_length,success\n" + rows)
    return path


def test_status_sets_a_run_from_scratch_beside_the_reference_at_the_same_steps(tmp_path):
    import numpy as np

    ref = reference_curve("terrain", "spatial")
    steps = [300_000, 500_000, 700_000]
    status = run_status(_fake_run(tmp_path / "scratch", steps))
    assert status.reference_length == pytest.approx(np.mean(np.interp(steps, ref["step"], ref["length_mean"])))
    assert ref["length_mean"][2] < status.reference_length < ref["length_mean"][0]
    warm = run_status(_fake_run(tmp_path / "warm", steps, init_from="campaign/x/best.pt"))
    assert warm.reference_length is None and warm.steps_before is None  # its start is gone: steps behind unknown
    early = run_status(_fake_run(tmp_path / "early", [16_384, 300_000]))
    assert early.reference_length is None  # before the reference's first point
    assert status.hours_left is None  # no budget in its config
    budget = run_status(_fake_run(tmp_path / "budget", steps, total_timesteps=1_100_000))
    # 400k steps in the 20 wall-seconds between the first and last rows: 400k more take 20 s
    assert budget.hours_left == pytest.approx(20 / 3600)
    assert main(["campaign", "status", str(tmp_path / "scratch"), str(tmp_path / "warm")]) == 0
    # `campaign/*` also matches the folder's README: passed over, unless nothing else is left
    (tmp_path / "README.md").write_text("runs\n")
    assert main(["campaign", "status", str(tmp_path / "scratch"), str(tmp_path / "README.md")]) == 0
    assert main(["campaign", "status", str(tmp_path / "README.md")]) == 2


def test_a_sweep_trial_is_set_beside_its_cells_reference_has_no_bar_and_cannot_ship(tmp_path, capsys):
    import numpy as np

    from vsearch_core.experiments.thesis_sweeps import reference_curve as cell_reference

    steps = [1_000_000, 1_500_000, 2_000_000]
    g15 = run_status(_fake_run(tmp_path / "g15", steps, env="gaussian", agent="temporal", grid=15))
    ref = cell_reference("figure-4-1", 15, "temporal", steps[-1])
    assert g15.cell == ("figure-4-1", 15)
    assert g15.reference_length == pytest.approx(np.mean(np.interp(steps, ref["step"], ref["length_mean"])))
    # the thesis's 15x15 runs, some 900 steps there, not its Table 4.1 (10x10) run's some 200
    assert g15.reference_length > 1.5 * run_status(_fake_run(tmp_path / "g10", steps, env="gaussian", agent="temporal",
                                                              grid=10)).reference_length
    levels = run_status(_fake_run(tmp_path / "n500", steps, agent="temporal", train_levels=500))
    assert levels.cell == ("figure-4-2", 500) and levels.reference_length is not None
    # Table 4.1's setting, named or not, is no cell: a 10x10 gaussian trial and an unlimited terrain one
    assert run_status(tmp_path / "g10").cell is None
    assert run_status(_fake_run(tmp_path / "nall", steps, train_levels=None)).cell is None
    assert main(["campaign", "status", str(tmp_path / "g15"), str(tmp_path / "n500")]) == 0
    out = capsys.readouterr().out
    assert "none: a cell of figure-4-1 (15×15 grid)" in out and "none: a cell of figure-4-2 (500 training levels)" in out
    assert "greedy" not in out
    # and its figure sets it beside that cell's reference curve too
    check_figure(plot_run(tmp_path / "g15", tmp_path / "g15.png"), size=(11, 4), dpi=110, colours=("gray",), min_pixels=20)
    with pytest.raises(SpecError, match="cannot ship as that row"):
        ship(tmp_path / "n500", shipped_dir=tmp_path / "shipped")
    assert not (tmp_path / "shipped").exists()


def test_status_and_plot_set_a_warm_start_beside_the_reference_after_its_chains_steps(tmp_path):
    import numpy as np

    from vsearch_core.agents.actor_critic import make_agent
    from vsearch_core.agents.checkpoint import save_checkpoint

    ref = reference_curve("terrain", "spatial")
    start = save_checkpoint(tmp_path / "terrain_spatial_s1" / "best.pt", make_agent("spatial", (10, 10)), env="terrain",
                            train_levels=None, global_step=2_000_000, config={"env": "terrain", "agent": "spatial", "seed": 1})
    steps = [300_000, 500_000, 700_000]
    warm = run_status(_fake_run(tmp_path / "warm", steps, init_from=str(start)))
    assert warm.steps_before == 2_000_000
    # beside the reference at 2.3M-2.7M steps of experience, not at 0.3M-0.7M
    assert warm.reference_length == pytest.approx(np.mean(np.interp([2_000_000 + s for s in steps], ref["step"], ref["length_mean"])))
    assert run_status(_fake_run(tmp_path / "scratch", steps)).steps_before == 0
    # the reference in grey, the baseline's bar in red and the shipped step as a dotted purple line,
    # on the 11x4 inch figure at 110 dpi
    shipped = plot_run(tmp_path / "warm", tmp_path / "warm.png", shipped_step=500_000)
    check_figure(shipped, size=(11, 4), dpi=110, colours=("gray",), thin=("purple", "red"), min_pixels=20)
    # the plot draws the start's own run too, cut where the warm start left it
    from vsearch_core.research.campaign import history

    assert [len(seg.progress) for seg in history(tmp_path / "warm", str(start))] == [0, 3]  # s1's log not there yet
    (tmp_path / "terrain_spatial_s1" / "progress.csv").write_text(
        "global_step,wall_s,episode_length,success\n1000000,10,300,0.9\n2000000,20,200,0.95\n3000000,30,150,1\n")
    segments = history(tmp_path / "warm", str(start))
    assert [(seg.name, seg.offset, len(seg.progress)) for seg in segments] == [
        ("terrain_spatial_s1", 0, 2), ("warm", 2_000_000, 3)]
    assert history(tmp_path / "warm", str(tmp_path / "gone.pt")) == []  # an unreadable start places nothing
    # now with s1's training curve (blue) before the warm start, and no shipped line
    chained = check_figure(plot_run(tmp_path / "warm", tmp_path / "warm.png"), size=(11, 4), dpi=110,
                           colours=("gray", "blue"), min_pixels=20, thin=("red",))
    assert not blend_mask_of(chained, TAB["purple"]).any()


def test_archive_takes_checkpoints_out_and_keeps_the_chain_readable(tmp_path, monkeypatch):
    from vsearch_core.agents.actor_critic import make_agent
    from vsearch_core.agents.checkpoint import save_checkpoint
    from vsearch_core.research.campaign import archive_run, read_archive, steps_behind

    monkeypatch.chdir(tmp_path)
    first = Path("campaign/terrain_spatial_s1")
    save_checkpoint(first / "init.pt", make_agent("spatial", (10, 10)), env="terrain", train_levels=None,
                    global_step=1_000_000, config={"env": "terrain", "agent": "spatial", "seed": 9, "init_from": None})
    save_checkpoint(first / "best.pt", make_agent("spatial", (10, 10)), env="terrain", train_levels=None,
                    global_step=3_000_000, config={"env": "terrain", "agent": "spatial", "seed": 1,
                                                   "init_from": str(first / "init.pt")})
    (first / "config.json").write_text(json.dumps({"env": "terrain", "agent": "spatial", "seed": 1}))
    before = steps_behind(str(first / "best.pt"))
    assert before == 3_000_000 + 1_000_000

    with pytest.raises(SpecError, match="commit it first"):
        archive_run(first, commit_of=lambda path: None)
    assert (first / "best.pt").is_file(), "nothing is removed when the archive cannot point at a commit"
    entries = archive_run(first, keep=["best.pt"], commit_of=lambda path: "abc123")
    assert set(entries) == {"init.pt"} and (first / "best.pt").is_file() and not (first / "init.pt").exists()
    assert entries["init.pt"]["global_step"] == 1_000_000 and entries["init.pt"]["commit"] == "abc123"
    assert entries["init.pt"]["restore"] == "git show abc123:campaign/terrain_spatial_s1/init.pt > campaign/terrain_spatial_s1/init.pt"
    archive_run(first, commit_of=lambda path: "def456")
    assert set(read_archive(first)) == {"init.pt", "best.pt"} and not (first / "best.pt").exists()
    assert steps_behind(str(first / "best.pt")) == before, "the chain is read from archive.json"
    assert json.loads((first / "archive.json").read_text())["written_by"].startswith("vsearch campaign archive")


def test_restore_brings_an_archived_checkpoint_back_byte_for_byte(tmp_path, monkeypatch):
    """A run paused between pieces is archived; restore_run writes its checkpoint back from the history,
    checked against the archived SHA-256, and writes nothing when the history holds another version."""
    from vsearch_core.agents.actor_critic import make_agent
    from vsearch_core.agents.checkpoint import save_checkpoint
    from vsearch_core.research.campaign import archive_run, restore_run

    monkeypatch.chdir(tmp_path)
    run = Path("campaign/gaussian_spatial_s21")
    save_checkpoint(run / "checkpoint.pt", make_agent("spatial", (10, 10)), env="gaussian", train_levels=None,
                    global_step=2_048, config={"env": "gaussian", "agent": "spatial", "seed": 21})
    (run / "config.json").write_text(json.dumps({"env": "gaussian", "agent": "spatial", "seed": 21}))
    history = {("c0ffee", "campaign/gaussian_spatial_s21/checkpoint.pt"): (run / "checkpoint.pt").read_bytes()}
    archive_run(run, commit_of=lambda path: "c0ffee")
    assert not (run / "checkpoint.pt").exists()

    with pytest.raises(SpecError, match="not the archived version"):
        restore_run(run, show=lambda commit, path: b"another version")
    assert not (run / "checkpoint.pt").exists() and not list(run.glob("*.restoring"))
    assert restore_run(run, show=lambda commit, path: history[(commit, path)]) == ["checkpoint.pt"]
    assert (run / "checkpoint.pt").read_bytes() == history[("c0ffee", "campaign/gaussian_spatial_s21/checkpoint.pt")]
    assert restore_run(run, show=lambda commit, path: b"") == [], "a file in the tree is left as it is"
    with pytest.raises(SpecError, match="does not list it"):
        restore_run(run, ["best.pt"], show=lambda commit, path: b"")


def test_a_finished_runs_checkpoint_is_deleted_not_archived(tmp_path, monkeypatch, capsys):
    """At its budget a run has agent.pt and resumes nothing: its 14 MB checkpoint.pt never needs a commit,
    and the entry of the pause before (which campaign.sh would restore and resume from) goes too."""
    from vsearch_core.agents.actor_critic import make_agent
    from vsearch_core.agents.checkpoint import save_checkpoint
    from vsearch_core.research.campaign import archive_run, read_archive

    monkeypatch.chdir(tmp_path)
    run = Path("campaign/gaussian_spatial_s23")
    config = {"env": "gaussian", "agent": "spatial", "seed": 23}
    save_checkpoint(run / "checkpoint.pt", make_agent("spatial", (10, 10)), env="gaussian", train_levels=None,
                    global_step=2_048, config=config)
    (run / "config.json").write_text(json.dumps(config))
    archive_run(run, commit_of=lambda path: "c0ffee")  # a pause between pieces
    assert set(read_archive(run)) == {"checkpoint.pt"}
    for name in ("checkpoint.pt", "best.pt", "agent.pt"):  # the next piece reaches the budget
        save_checkpoint(run / name, make_agent("spatial", (10, 10)), env="gaussian", train_levels=None,
                        global_step=4_096, config=config)
    with pytest.raises(SpecError, match="commit it first"):  # the weights it archives still need their commit
        archive_run(run, commit_of=lambda path: None)
    assert (run / "checkpoint.pt").is_file() and set(read_archive(run)) == {"checkpoint.pt"}, "a refusal removes nothing"
    assert archive_run(run, keep=["best.pt", "agent.pt"], commit_of=lambda path: None) == {}
    assert not (run / "checkpoint.pt").exists() and (run / "agent.pt").is_file() and (run / "best.pt").is_file()
    assert read_archive(run) == {}, "no entry restores a mid-training state into a finished run"
    # through the CLI, which says what it did
    save_checkpoint(run / "checkpoint.pt", make_agent("spatial", (10, 10)), env="gaussian", train_levels=None,
                    global_step=4_096, config=config)
    assert main(["campaign", "archive", str(run), "--keep", "best.pt", "agent.pt"]) == 0
    assert "checkpoint.pt deleted, not archived: the run is finished" in capsys.readouterr().out
    assert not (run / "checkpoint.pt").exists()
