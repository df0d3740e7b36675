"""Paired comparisons: the bootstrap on cases with a known answer, --levels, and `vsearch compare` end to end."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from vsearch_core.cli import CliError, main, parse_levels
from vsearch_core.compare import paired_bootstrap, per_level_values
from vsearch_core.envs.specs import FRESH_LEVEL_START, NUM_FRESH_LEVELS, TEST_LEVEL_START, VALIDATION_LEVEL_START


def test_a_constant_difference_has_a_zero_width_interval():
    base = np.random.default_rng(1).uniform(40, 200, size=50)  # hard and easy levels alike
    d = paired_bootstrap(base - 7.0, base, metric="length", resamples=2000)
    assert d.difference == pytest.approx(-7.0) and d.low == pytest.approx(-7.0) and d.high == pytest.approx(-7.0)
    assert d.verdict == "better", "shorter is better for length"
    assert paired_bootstrap(base + 0.01, base, metric="spl", resamples=2000).verdict == "better", "higher SPL is better"
    assert paired_bootstrap(base + 7.0, base, metric="length", resamples=2000).verdict == "worse"


def test_the_interval_matches_the_normal_theory_and_the_pairing_removes_level_difficulty():
    rng = np.random.default_rng(2)
    levels = 400
    difficulty = rng.uniform(40, 300, size=levels)  # far wider than the paired noise
    noise = rng.normal(0, 10, size=levels)
    d = paired_bootstrap(difficulty + 2 + noise, difficulty, resamples=20_000)
    expected_half_width = 1.96 * noise.std(ddof=1) / np.sqrt(levels)
    assert (d.high - d.low) / 2 == pytest.approx(expected_half_width, rel=0.08)
    assert d.low < d.difference < d.high and d.difference == pytest.approx(2 + noise.mean())


def test_the_interval_covers_the_truth_about_95_percent_of_the_time():
    rng = np.random.default_rng(3)
    covered = 0
    trials = 200
    for _ in range(trials):
        diff = rng.normal(1.0, 5.0, size=60)
        d = paired_bootstrap(diff, np.zeros(60), resamples=1000, seed=int(rng.integers(1 << 30)))
        covered += d.low <= 1.0 <= d.high
    assert 0.89 <= covered / trials <= 0.99


def test_training_seeds_widen_the_interval():
    rng = np.random.default_rng(4)
    base = rng.uniform(50, 150, size=100)
    one_seed = base[None, :] - 3 + rng.normal(0, 2, size=(1, 100))
    # three seeds that land 10 steps apart: the seed is now the larger source of doubt
    three = np.stack([base - 3 + off + rng.normal(0, 2, size=100) for off in (-10, 0, 10)])
    narrow = paired_bootstrap(one_seed, base[None, :], resamples=4000)
    wide = paired_bootstrap(three, base[None, :], resamples=4000)
    assert wide.seeds == (3, 1) and (wide.high - wide.low) > 4 * (narrow.high - narrow.low)
    assert wide.verdict == "tie" and narrow.verdict == "better"


def test_bad_inputs_are_refused():
    with pytest.raises(ValueError, match="same levels"):
        paired_bootstrap(np.zeros(5), np.zeros(6))
    with pytest.raises(ValueError, match="NaN"):
        paired_bootstrap(np.array([1.0, np.nan]), np.zeros(2))


def test_levels_option_names_every_block(tmp_path):
    assert parse_levels("test")[0][0] == TEST_LEVEL_START
    assert parse_levels("validation")[0][0] == VALIDATION_LEVEL_START
    fresh, label = parse_levels("fresh")
    assert fresh == list(range(FRESH_LEVEL_START, FRESH_LEVEL_START + NUM_FRESH_LEVELS)) and "400 fresh" in label
    assert parse_levels("5_000:3")[0] == [5000, 5001, 5002]
    ids = tmp_path / "ids.txt"
    ids.write_text("# a study's pool\n8346088399734209630\n7, 9\n")
    assert parse_levels(str(ids))[0] == [8346088399734209630, 7, 9]
    for bad, message in (("5:x", "two integers"), ("nowhere", "none of them"), ("-1:4", "START >= 0")):
        with pytest.raises(CliError, match=message):
            parse_levels(bad)
    ids.write_text("12 twelve\n")
    with pytest.raises(CliError, match="integer level ids"):
        parse_levels(str(ids))


def test_evaluate_plays_exactly_the_levels_given(tmp_path):
    from vsearch_core.envs.specs import make_spec
    from vsearch_core.evaluation import evaluate
    from vsearch_core.policies import make_policy

    out = subprocess.run([sys.executable, "-m", "vsearch_core.cli", "evaluate", "--env", "gaussian", "--agent", "greedy",
                          "--levels", "3000000007:4", "--runs", "1", "--json"], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    data = json.loads(out.stdout)
    direct = evaluate(make_spec("gaussian"), make_policy("greedy", make_spec("gaussian")), levels=range(3000000007, 3000000011), runs=1)
    assert data["episodes"] == 4 and data["levels"] == "4 levels from 3,000,000,007"
    assert data["length"]["mean"] == direct.summary()["length"]["mean"]


def test_a_play_given_to_compare_is_used_only_if_it_is_of_the_comparisons_levels_and_runs():
    from vsearch_core.compare import compare_agents
    from vsearch_core.envs.specs import make_spec
    from vsearch_core.evaluation import evaluate
    from vsearch_core.policies import make_policy

    spec = make_spec("gaussian")
    levels = list(range(3000000007, 3000000010))
    greedy = evaluate(spec, make_policy("greedy", spec), levels=levels, runs=2)
    kwargs = dict(labels=("greedy", "exhaustive"), runs=2, levels_label="3 fresh levels")
    _, played = compare_agents(spec, [["greedy"], ["exhaustive"]], levels, played=[[greedy], [None]], **kwargs)
    _, replayed = compare_agents(spec, [["greedy"], ["exhaustive"]], levels, **kwargs)
    assert played["per_level"] == replayed["per_level"] and played["metrics"] == replayed["metrics"]
    # another level, or another run seed, is refused rather than paired with the wrong episodes
    for other in (evaluate(spec, make_policy("greedy", spec), levels=levels[::-1], runs=2),
                  evaluate(spec, make_policy("greedy", spec), levels=levels, runs=2, seed=1)):
        with pytest.raises(ValueError, match="not of these 3 levels"):
            compare_agents(spec, [["greedy"], ["exhaustive"]], levels, played=[[other], [None]], **kwargs)


def test_per_level_values_count_a_failure_at_its_steps():
    from vsearch_core.envs.specs import make_spec
    from vsearch_core.evaluation import evaluate
    from vsearch_core.policies import make_policy

    spec = make_spec("gaussian")
    result = evaluate(spec, make_policy("random", spec), levels=range(5_000_000_000, 5_000_000_006), runs=2)
    values = per_level_values(result)
    steps = np.array([[e.steps for e in run] for run in result.records], dtype=float)
    assert values["length"].tolist() == steps.mean(axis=0).tolist()
    assert set(values) == {"length", "spl", "success"} and values["spl"].shape == (6,)


def test_compare_cli_gives_a_verdict_and_writes_json(tmp_path, capsys):
    out = tmp_path / "cmp.json"
    code = main(["compare", "--env", "gaussian", "--agents", "exhaustive", "random", "--levels", "5000000000:12",
                 "--runs", "1", "--resamples", "2000", "--quiet", "--out", str(out)])
    assert code == 0
    printed = capsys.readouterr().out
    assert "exhaustive against random" in printed and "better" in printed
    report = json.loads(out.read_text())
    assert report["metrics"]["length"]["verdict"] == "better" and report["metrics"]["length"]["ci95"][1] < 0
    assert report["level_ids"][0] == "5000000000" and len(report["per_level"]["a"][0]["length"]) == 12


def test_compare_takes_several_seeds_of_one_agent(tmp_path, capsys):
    from vsearch_core.agents.actor_critic import ActorCritic
    from vsearch_core.agents.checkpoint import save_checkpoint

    seeds = []
    for i in range(2):
        run = tmp_path / f"s{i}"
        run.mkdir()
        save_checkpoint(run / "best.pt", ActorCritic("temporal", (10, 10)), env="gaussian", train_levels=None, config={}, global_step=0)
        seeds.append(str(run))
    code = main(["compare", "--env", "gaussian", "--agents", "temporal", "exhaustive", "--seeds", *seeds,
                 "--levels", "5000000000:3", "--runs", "1", "--resamples", "1000", "--quiet", "--json"])
    assert code == 0
    report = json.loads(capsys.readouterr().out)
    assert report["metrics"]["length"]["seeds"] == [2, 1] and len(report["a"]["seeds"]) == 2
    assert main(["compare", "--env", "gaussian", "--agents", str(tmp_path), "exhaustive", "--levels", "1:3"]) == 2
    assert "without best.pt" in capsys.readouterr().err


def test_reports_name_files_relative_to_the_working_directory(tmp_path, monkeypatch):
    """A committed report must not carry the absolute path of the machine that wrote it."""
    from vsearch_core.compare import shown_path

    monkeypatch.chdir(tmp_path)
    assert shown_path(str(tmp_path / "campaign" / "run" / "best.pt")) == "campaign/run/best.pt"
    assert shown_path("greedy") == "greedy"
    assert shown_path("campaign/run/best.pt") == "campaign/run/best.pt"
    outside = str(tmp_path.parent / "elsewhere.pt")
    assert shown_path(outside) == outside


def _written_comparison(path, a_seeds, b):
    """A report as `vsearch compare --out` writes it, from given per-level lengths (SPL and success fixed)."""
    from vsearch_core.compare import compare_values

    side = lambda lengths: {"length": np.asarray(lengths, float), "spl": np.full(len(lengths), 0.5),  # noqa: E731
                            "success": np.ones(len(lengths))}
    a, bb = [side(s) for s in a_seeds], [side(b)]
    rows = compare_values(a, bb, resamples=2000, seed=0)
    report = {"levels": f"the {len(b)} test levels", "runs": 3, "resamples": 2000, "bootstrap_seed": 0,
              "a": {"agent": "temporal", "seeds": [f"run{i}/best.pt" for i in range(len(a_seeds))]},
              "b": {"agent": "greedy", "seeds": ["greedy"]}, "metrics": {r.metric: r.as_dict() for r in rows},
              "per_level": {"a": [{m: v[m].tolist() for m in v} for v in a], "b": [{m: v[m].tolist() for m in v} for v in bb]}}
    path.write_text(json.dumps(report))
    return report


def test_a_written_comparison_is_reread_exactly_and_each_seed_judged_alone(tmp_path, capsys):
    """Two seeds 10 steps either side of the baseline on every level: together a tie, alone one better, one worse."""
    rng = np.random.default_rng(3)
    b = rng.uniform(50, 150, size=40)
    path = tmp_path / "cmp.json"
    _written_comparison(path, [b - 10, b + 10], b)
    assert main(["compare", "--report", str(path), "--by-seed", "--json"]) == 0
    got = json.loads(capsys.readouterr().out)
    assert got["reproduces_written_intervals"] is True and got["metrics"]["length"]["verdict"] == "tie"
    alone = [s["metrics"]["length"] for s in got["by_seed"]]
    assert [s["file"] for s in got["by_seed"]] == ["run0/best.pt", "run1/best.pt"]
    assert alone[0]["ci95"] == pytest.approx([-10, -10]) and alone[0]["verdict"] == "better"
    assert alone[1]["ci95"] == pytest.approx([10, 10]) and alone[1]["verdict"] == "worse"
    assert main(["compare", "--report", str(path), "--by-seed"]) == 0
    printed = capsys.readouterr().out
    assert "reproduced exactly" in printed and printed.count("alone against greedy") == 2


def test_a_written_comparison_whose_intervals_do_not_match_its_values_is_named(tmp_path, capsys):
    b = np.linspace(40, 120, 30)
    path = tmp_path / "cmp.json"
    report = _written_comparison(path, [b - 5], b)
    report["metrics"]["length"]["ci95"] = [-9.0, -8.0]  # an edited interval
    path.write_text(json.dumps(report))
    assert main(["compare", "--report", str(path)]) == 0
    assert "differ in length" in capsys.readouterr().out


def test_rereading_refuses_bad_reports_with_a_clear_error(tmp_path, capsys):
    junk, partial, good = tmp_path / "junk.json", tmp_path / "partial.json", tmp_path / "good.json"
    junk.write_text("{not json")
    partial.write_text(json.dumps({"resamples": 2000, "per_level": {"a": [{"length": [1, 2]}]}}))
    _written_comparison(good, [[1.0, 2.0, 3.0]], [2.0, 3.0, 4.0])
    for argv, message in ((["--report", str(junk)], "junk.json"), (["--report", str(partial)], "per-level values"),
                          (["--report", str(tmp_path / "missing.json")], "cannot read"),
                          (["--report", str(good), "--env", "gaussian"], "leave out --env"),
                          (["--by-seed"], "--env and --agents are required")):
        assert main(["compare", *argv]) == 2, argv
        assert message in capsys.readouterr().err, argv
