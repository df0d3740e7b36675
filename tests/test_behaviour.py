"""Search behaviour (`vsearch_core/behaviour.py`): counted by hand on a made-up episode, and
held to invariants on episodes the engine played."""


import pytest

from tests.test_cli_evaluate import evaluate_both_ways, run_cli
from vsearch_core.behaviour import episode_behaviour, search_behaviour
from vsearch_core.engine import Action
from vsearch_core.envs.specs import make_spec
from vsearch_core.evaluation import evaluate
from vsearch_core.policies import make_policy
from vsearch_core.replay import Replay

U, D, L, R, I = (int(a) for a in Action)


def made_up_episode() -> Replay:
    """Two targets share (0, 1), a third sits at (2, 2). The player steps onto (0, 1), walks
    off it, bumps the top edge, presses on an empty cell, comes back and finds the pair."""
    return Replay(
        env="gaussian", grid=(5, 5), level=0, player="agent", agent="hand",
        actions=[R, L, U, I, R, I],
        positions=[(0, 0), (0, 1), (0, 0), (0, 0), (0, 0), (0, 1), (0, 1)],
        found_steps=[6, 6],
        target_cells=[(0, 1), (0, 1), (2, 2)],
    )


def test_counts_on_a_made_up_episode():
    b = episode_behaviour(made_up_episode())
    assert (b.steps, b.moves, b.blocked, b.revisits, b.cells_visited) == (6, 4, 1, 2, 2)
    assert (b.target_cells, b.passed_over) == (2, 1)  # (0, 1) was left once; (2, 2) was never reached
    assert (b.presses, b.wasted_presses) == (2, 1)  # one press found both targets of its cell


def test_pooled_shares_are_ratios_of_sums():
    one = made_up_episode()
    straight = Replay(env="gaussian", grid=(5, 5), level=1, player="agent", agent="hand",
                      actions=[D, D, I], positions=[(0, 0), (1, 0), (2, 0), (2, 0)],
                      found_steps=[3], target_cells=[(2, 0)])
    pooled = search_behaviour([one, straight])
    assert pooled["episodes"] == 2 and pooled["mean_steps"] == 4.5
    assert pooled["revisit_share"] == 2 / 5  # 3 + 2 moves entered a cell, 2 of them one seen before
    assert pooled["blocked_share"] == 1 / 6
    assert pooled["cells_visited"] == 2.5 and pooled["coverage"] == 5 / 50
    assert pooled["passed_over_share"] == 1 / 3 and pooled["episodes_passing_over"] == 0.5
    assert pooled["wasted_press_share"] == 1 / 3
    assert search_behaviour([]) == {"episodes": 0}


@pytest.mark.parametrize("agent", ["exhaustive", "random"])
def test_invariants_on_played_episodes(agent):
    spec = make_spec("gaussian")
    result = evaluate(spec, make_policy(agent, spec), episodes=6, runs=1)
    for replay in result.records[0]:
        b = episode_behaviour(replay)
        # every move that entered a cell not seen before added exactly one cell
        assert b.moves - b.blocked - b.revisits == b.cells_visited - 1
        assert b.moves + b.presses == b.steps
        assert b.cells_visited <= spec.grid[0] * spec.grid[1]
        if agent == "exhaustive":  # the oracle detector presses exactly on unfound targets
            assert b.passed_over == 0 and b.wasted_presses == 0
    groups = result.behaviour()
    assert groups["all"]["episodes"] == 6
    median = result.length_distribution()["p50"]
    tail = [e for e in result.records[0] if e.success and e.steps > 2 * median]
    assert groups["over_2x_median"] == search_behaviour(tail)


def test_evaluate_behaviour_in_json_and_in_the_table():
    data, result = evaluate_both_ways("--behaviour", "random", 3, 1)
    assert data["behaviour"] == result.behaviour()
    table = run_cli("evaluate", "--env", "gaussian", "--agent", "exhaustive", "--episodes", "3", "--runs", "1",
                    "--behaviour")
    assert table.returncode == 0, table.stderr
    assert "all episodes (3)" in table.stdout and "moves into a visited cell" in table.stdout
    assert "target cells left unfound" in table.stdout
