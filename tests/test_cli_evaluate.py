"""`vsearch evaluate` through a real subprocess, as a user runs it."""

import json
import subprocess
import sys

import pytest

KEYS = {"env", "agent", "episodes", "runs", "spl", "success", "length"}


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "vsearch_core.cli", *args], capture_output=True, text=True, timeout=300)


def test_evaluate_json_is_one_object():
    out = run_cli("evaluate", "--env", "gaussian", "--agent", "greedy", "--episodes", "3", "--runs", "2", "--json")
    assert out.returncode == 0, out.stderr
    data = json.loads(out.stdout)  # exactly one JSON object on stdout
    assert set(data) == KEYS
    assert data["env"] == "gaussian" and data["episodes"] == 3 and data["runs"] == 2
    for k in ("spl", "success", "length"):
        assert set(data[k]) == {"mean", "std"}
    assert 0 <= data["spl"]["mean"] <= 1 and data["success"]["mean"] == 1.0


def test_evaluate_prints_a_table():
    out = run_cli("evaluate", "--env", "gaussian", "--grid", "5", "--agent", "exhaustive", "--episodes", "2", "--runs", "1")
    assert out.returncode == 0, out.stderr
    assert "SPL" in out.stdout and "length" in out.stdout and "5x5" in out.stdout


def test_evaluate_on_the_validation_split_plays_the_validation_levels():
    from vsearch_core.envs.specs import make_spec, validation_levels
    from vsearch_core.evaluation import evaluate
    from vsearch_core.policies import make_policy

    out = run_cli("evaluate", "--env", "gaussian", "--agent", "random", "--split", "validation",
                  "--episodes", "3", "--runs", "1", "--json")
    assert out.returncode == 0, out.stderr
    data = json.loads(out.stdout)
    assert data["split"] == "validation" and data["episodes"] == 3
    spec = make_spec("gaussian")
    expected = evaluate(spec, make_policy("random", spec), levels=validation_levels(3), runs=1).summary()
    on_test = evaluate(spec, make_policy("random", spec), episodes=3, runs=1).summary()
    assert data["length"] == expected["length"] and data["spl"] == expected["spl"]
    assert (on_test["length"], on_test["spl"]) != (expected["length"], expected["spl"])  # not the test levels
    table = run_cli("evaluate", "--env", "gaussian", "--agent", "greedy", "--split", "validation", "--episodes", "2", "--runs", "1")
    assert table.returncode == 0 and "2 validation levels" in table.stdout


@pytest.mark.parametrize(
    "args, message",
    [
        (["--env", "mars", "--agent", "random"], "invalid choice"),
        (["--env", "gaussian", "--grid", "1", "--agent", "random"], "out of range"),
        (["--env", "gaussian", "--grid", "abc", "--agent", "random"], "grid must be"),
        (["--env", "camera", "--grid", "12", "--agent", "random"], "fixed"),
        (["--env", "terrain", "--agent", "handcrafted"], "only works on"),
        (["--env", "gaussian", "--agent", "nobody"], "unknown agent"),
        (["--env", "gaussian", "--agent", "random", "--episodes", "0"], "at least 1"),
        (["--env", "gaussian", "--agent", "random", "--split", "train"], "invalid choice"),
        (["--env", "gaussian", "--agent", "random", "--split", "validation", "--episodes", "2000000"], "validation sets hold"),
    ],
)
def test_bad_input_gets_a_clear_error_not_a_traceback(args, message):
    out = run_cli("evaluate", *args)
    assert out.returncode == 2
    assert message in out.stderr
    assert "Traceback" not in out.stderr


def evaluate_both_ways(flag, agent, episodes, runs):
    """`vsearch evaluate --env gaussian ... FLAG --json`'s object, and the same evaluation called directly."""
    from vsearch_core.envs.specs import make_spec
    from vsearch_core.evaluation import evaluate
    from vsearch_core.policies import make_policy

    out = run_cli("evaluate", "--env", "gaussian", "--agent", agent, "--episodes", str(episodes), "--runs", str(runs),
                  flag, "--json")
    assert out.returncode == 0, out.stderr
    spec = make_spec("gaussian")
    return json.loads(out.stdout), evaluate(spec, make_policy(agent, spec), episodes=episodes, runs=runs)


def test_evaluate_lengths_reports_the_distribution_of_successful_episodes():
    data, result = evaluate_both_ways("--lengths", "random", 4, 2)
    dist = data["length_distribution"]
    won = sorted(e.steps for run in result.records for e in run if e.success)
    assert dist["n"] == len(won) and dist["max"] == won[-1]
    assert dist["p10"] <= dist["p50"] <= dist["p90"] <= dist["p99"] <= dist["max"]
    assert dist["share_over_2x_median"] == sum(w > 2 * dist["p50"] for w in won) / len(won)
    table = run_cli("evaluate", "--env", "gaussian", "--agent", "exhaustive", "--episodes", "3", "--runs", "1", "--lengths")
    assert table.returncode == 0, table.stderr
    assert "lengths of 3 successful episodes: p10" in table.stdout and "over twice the median" in table.stdout


def test_length_distribution_without_a_success_says_so():
    from vsearch_core.evaluation import Evaluation

    empty = Evaluation("gaussian", (10, 10), "x", 0, 1, [], [[]]).length_distribution()
    assert empty["n"] == 0 and empty["p50"] is None and empty["max"] is None
