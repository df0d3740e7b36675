"""A row over its training seeds: the recipe check, the shipping rule, mean ± std over seeds, and shipping once final."""

from __future__ import annotations

import json
import shutil

import pytest

from vsearch_core.agents.ppo import PPOConfig, train
from vsearch_core.cli import main
from vsearch_core.envs.specs import SpecError
from vsearch_core.research import seeds as seeds_module
from vsearch_core.research.seeds import budget_steps, check_row, over_seeds, score_row, ship_row


def _seed_run(root, seed, **overrides):
    """A 32-step gaussian temporal run: one recipe, this seed."""
    run = root / f"gaussian_temporal_s{seed}"
    config = dict(env="gaussian", agent="temporal", num_envs=4, num_steps=8, num_minibatches=2, update_epochs=1,
                  total_timesteps=32, seed=seed, validate_every=32, validation_episodes=2)
    train(PPOConfig(**{**config, **overrides}), run)
    return run


@pytest.fixture(scope="module")
def row(tmp_path_factory):
    root = tmp_path_factory.mktemp("row")
    return [_seed_run(root, s) for s in (21, 22, 23)]


@pytest.fixture
def s22_agent_picked(monkeypatch):
    """32-step policies are far from the bar: their validation figures fixed so that s22's agent.pt is
    the rule's pick (test and fresh play stay real). Yields the (run, file) pairs scored."""
    import vsearch_core.research.campaign as campaign

    played = []

    def fixed(spec, path, levels):
        played.append((path.parent.name, path.name))
        if (path.parent.name, path.name) == ("gaussian_temporal_s22", "agent.pt"):
            return {"spl": 0.3, "success": 1.0, "length": 50.0}
        return {"spl": 0.2, "success": 0.96, "length": 60.0}

    monkeypatch.setattr(seeds_module, "validation_score", fixed)
    monkeypatch.setattr(campaign, "validation_score", fixed)
    return played


def test_a_rows_seeds_share_one_recipe_and_differ_in_the_seed(row, tmp_path):
    assert [s.seed for s in check_row(row)] == [21, 22, 23]
    other = _seed_run(tmp_path, 24, ent_coef=0.02)
    with pytest.raises(SpecError, match="not a seed of .* ent_coef 0.01 against 0.02"):
        check_row([*row, other])
    with pytest.raises(SpecError, match="named twice"):
        check_row([row[0], row[0]])
    with pytest.raises(SpecError, match="name a row's seed runs"):
        check_row([])


def test_the_rule_takes_the_shortest_seed_with_the_bars_success(row, monkeypatch):
    # known answers: per seed and file, the validation figures the rule orders
    fixed = {
        ("gaussian_temporal_s21", "best.pt"): {"spl": 0.30, "success": 0.97, "length": 90.0},
        ("gaussian_temporal_s21", "agent.pt"): {"spl": 0.20, "success": 0.96, "length": 80.0},
        ("gaussian_temporal_s22", "best.pt"): {"spl": 0.50, "success": 0.90, "length": 40.0},  # below 0.95
        ("gaussian_temporal_s22", "agent.pt"): {"spl": 0.40, "success": 0.80, "length": 50.0},
        ("gaussian_temporal_s23", "best.pt"): {"spl": 0.25, "success": 0.99, "length": 85.0},
        ("gaussian_temporal_s23", "agent.pt"): {"spl": 0.10, "success": 0.90, "length": 30.0},
    }
    monkeypatch.setattr(seeds_module, "validation_score", lambda spec, path, levels: fixed[(path.parent.name, path.name)])
    result = score_row(row, validation_episodes=3)
    by_seed = {s["seed"]: s for s in result["seeds"]}
    # by default a final seed's files are its best validation weights and those at its budget
    assert all(set(s["candidates"]) == {"best.pt", "agent.pt"} for s in result["seeds"])
    # each seed stands by its shortest file with the bar's success (0.95 for a temporal row) ...
    assert by_seed[21]["file"] == "agent.pt" and by_seed[23]["file"] == "best.pt"
    # ... or, with none, by its best SPL, and it cannot ship
    assert by_seed[22]["file"] == "best.pt" and not by_seed[22]["meets_success"]
    assert result["ships"]["seed"] == 21 and result["ships"]["file"] == "agent.pt"
    # the row's figures: mean and population std over the three seeds' own figures
    length = result["validation"]["length"]
    assert length["n"] == 3 and length["mean"] == pytest.approx((80 + 40 + 85) / 3)
    assert length["std"] == pytest.approx(((80 - 68.333333) ** 2 + (40 - 68.333333) ** 2 + (85 - 68.333333) ** 2) ** 0.5 / 3 ** 0.5)
    assert result["validation_levels"] == "999000000..999000002" and result["final"]
    fixed = {k: {**v, "success": 0.5} for k, v in fixed.items()}
    assert score_row(row, validation_episodes=3)["ships"] is None


def test_ship_row_measures_each_seed_on_test_once_and_records_them(row, tmp_path, s22_agent_picked):

    played = s22_agent_picked
    shipped = tmp_path / "shipped"
    shipped.mkdir()
    table = tmp_path / "table-4-1.json"
    table.write_text(json.dumps({"levels": 2, "runs": 1, "rows": [{"env": "gaussian", "agent": "temporal", "note": "old"}]}))
    test_episodes = []
    verdicts = tmp_path / "verdicts"
    result = ship_row(row, shipped_dir=shipped, episodes=2, runs=1, validation_episodes=2, table_json=table,
                      verdicts_dir=verdicts, fresh_episodes=3, progress=test_episodes.append)
    assert result["shipped"] and result["seed"] == 22 and "agent.pt" in result["chosen_on"]
    # each seed's two files were played on validation once: the ship reuses the rule's score of its file
    assert sorted(played) == sorted((r.name, f) for r in row for f in ("best.pt", "agent.pt"))
    # the progress callback counts every sampled episode: each seed's test play (the ship's own
    # included), then the bar baseline on the test levels (the seeds' test plays are reused), then
    # the seeds and the baseline on the fresh block
    assert sum(test_episodes) == 3 * 2 * 1 + 1 * 2 * 1 + 4 * 3 * 1
    entry = json.loads((shipped / "metrics.json").read_text())["gaussian_temporal"]
    assert entry["seed"] == 22 and entry["seeds"]["ships"] == {"run": str(row[1]), "seed": 22, "file": "agent.pt"}
    recorded = entry["seeds"]
    assert [s["seed"] for s in recorded["seeds"]] == [21, 22, 23] and recorded["final"]
    # every seed played the test levels once, and the row's test figure is the spread over them
    assert all(s["test"]["episodes"] == 2 and s["test"]["runs"] == 1 for s in recorded["seeds"])
    spl = [s["test"]["spl"]["mean"] for s in recorded["seeds"]]
    assert recorded["test"]["spl"]["mean"] == pytest.approx(sum(spl) / 3)
    # the shipped seed's own test figure is the one the row's entry shows
    assert entry["test"]["spl"]["mean"] == pytest.approx(recorded["seeds"][1]["test"]["spl"]["mean"])
    # the shipped README lists each seed's figures under the policies' table
    readme = (shipped / "README.md").read_text()
    assert "| gaussian_temporal | s22 (ships) | agent.pt at 32 | 50.0 (1.000) |" in readme
    assert "| gaussian_temporal | mean ± std over 3 seeds |" in readme
    # Table 4.1's row is the spread over seeds, its SE formed as the thesis's (seeds' std/√3, levels' sd/√levels)
    (table_row,) = json.loads(table.read_text())["rows"]
    cell = table_row["spl"]["ours"]
    assert cell["n_seeds"] == 3 and cell["mean"] == pytest.approx(recorded["test"]["spl"]["mean"])
    assert cell["se"] == pytest.approx((cell["std"] ** 2 / 3 + cell["sd_levels"] ** 2 / cell["n_levels"]) ** 0.5)
    assert table_row["note"].startswith("mean ± std over 3 training seeds (s21, s22, s23)") and "ships s22" in table_row["note"]
    # the row against its bar (greedy for a temporal gaussian row), paired, on both blocks: each report where
    # Table 4.1's bar section reads it, its verdicts in the row
    from vsearch_core.experiments.verdicts import load_bar_verdicts

    bars = {e["block"]: e for e in load_bar_verdicts(verdicts)}
    assert set(bars) == {"test", "fresh"} and all(e["bar"] == "greedy" and e["seeds"] == 3 for e in bars.values())
    assert bars["test"]["levels"] == "the 2 test levels" and bars["fresh"]["levels"] == "the 3 fresh levels"
    assert recorded["verdicts"]["fresh"]["length"] == bars["fresh"]["metrics"]["length"]
    # the test block replays each seed's test episodes with the weights they were played with (the shipped
    # seed's as shipped): each seed's mean SPL is its test play's
    report = json.loads((verdicts / "gaussian_temporal_test.json").read_text())
    assert report["a"]["seeds"][1] == str(shipped / "gaussian_temporal.pt")
    assert [sum(v["spl"]) / len(v["spl"]) for v in report["per_level"]["a"]] == pytest.approx(
        [s["test"]["spl"]["mean"] for s in recorded["seeds"]])
    # and those reused episodes are the ones a fresh comparison plays: the report is the replay's, value for value
    from vsearch_core.compare import compare_agents
    from vsearch_core.envs.specs import make_spec, test_levels

    _, replayed = compare_agents(make_spec("gaussian"), [report["a"]["seeds"], ["greedy"]], test_levels(2),
                                 labels=("temporal", "greedy"), runs=1, levels_label="the 2 test levels")
    assert replayed["per_level"] == report["per_level"] and replayed["metrics"] == report["metrics"]


def test_a_seed_is_final_at_the_last_whole_batch_of_its_budget():
    # the gaussian spatial recipe's 64 x 16 batches: 8M steps end at 7,812 iterations
    assert budget_steps({"env": "gaussian", "agent": "spatial", "total_timesteps": 8_000_000, "num_envs": 64,
                         "num_steps": 16}) == 7_999_488


def test_over_seeds_forms_a_cell_as_the_thesis_forms_its_own():
    cells = [{"mean": m, "std": 0.0, "sd_levels": sd, "n_levels": 100} for m, sd in ((70.0, 20.0), (80.0, 30.0), (90.0, 40.0))]
    cell = over_seeds(cells, 100)
    assert cell["mean"] == pytest.approx(80.0) and cell["std"] == pytest.approx((200 / 3) ** 0.5)
    assert cell["sd_levels"] == pytest.approx(30.0)
    assert cell["se"] == pytest.approx(((200 / 3) / 3 + 30.0**2 / 100) ** 0.5)
    assert over_seeds([{"mean": None, "std": None}], 100)["se"] is None


def test_ship_row_waits_for_final_seeds_and_three_of_them(row, tmp_path):
    # the same three seeds with a budget of 64 steps: each stopped at 32, so none is final
    unfinished = []
    for run in row:
        copy = tmp_path / run.name
        shutil.copytree(run, copy)
        config = json.loads((copy / "config.json").read_text())
        (copy / "config.json").write_text(json.dumps({**config, "total_timesteps": 64}))
        unfinished.append(copy)
    assert not score_row(unfinished, validation_episodes=2)["final"]
    with pytest.raises(SpecError, match="still training: .*gaussian_temporal_s21 \\(32 of 64 steps\\)"):
        ship_row(unfinished, shipped_dir=tmp_path, episodes=2, runs=1, validation_episodes=2)
    with pytest.raises(SpecError, match="over 3 seeds"):
        ship_row(row[:2], shipped_dir=tmp_path, episodes=2, runs=1, validation_episodes=2)


def test_campaign_seeds_cli_prints_each_seed_and_the_rows_spread(row, capsys):
    assert main(["campaign", "seeds", *map(str, row), "--validation-episodes", "2", "--quiet"]) == 0
    out = capsys.readouterr().out
    assert all(f"gaussian_temporal_s{s}" in out for s in (21, 22, 23))
    assert "over 3 seeds (mean ± std)" in out and "rule: the shortest mean validation length" in out
    assert main(["campaign", "seeds", *map(str, row), "--validation-episodes", "2", "--quiet", "--json"]) == 0
    assert len(json.loads(capsys.readouterr().out)["seeds"]) == 3
    for bad, message in ((["--validation-episodes", "0"], "at least 1"), (["--candidates", "../best.pt"], "names of files")):
        assert main(["campaign", "seeds", *map(str, row), "--quiet", *bad]) == 2
        assert message in capsys.readouterr().err


def test_campaign_seeds_cli_ships_with_a_bar_for_the_test_play(row, tmp_path, monkeypatch, capsys, s22_agent_picked):
    shipped = tmp_path / "shipped"
    shipped.mkdir()
    real_ship_row = seeds_module.ship_row
    # never the package's shipped/ from a test: the same ship into a temporary folder, on 2 test levels
    monkeypatch.setattr(seeds_module, "ship_row", lambda run_dirs, **kw: real_ship_row(
        run_dirs, **{**kw, "shipped_dir": shipped, "episodes": 2, "table_json": None,
                     "verdicts_dir": tmp_path / "verdicts", "fresh_episodes": 2}))
    assert main(["campaign", "seeds", *map(str, row), "--validation-episodes", "2", "--runs", "1", "--ship"]) == 0
    captured = capsys.readouterr()
    assert "seeds on validation" in captured.err and "seeds on test" in captured.err
    assert "ships: gaussian_temporal_s22/agent.pt" in captured.out and "test, over seeds" in captured.out
    assert "against greedy on the 2 test levels (paired, 95 % CI): length " in captured.out
    assert "against greedy on the 2 fresh levels" in captured.out
    assert json.loads((shipped / "metrics.json").read_text())["gaussian_temporal"]["seed"] == 22
