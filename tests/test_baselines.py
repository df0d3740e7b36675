"""The scripted baselines follow Algorithms 2–5 and act through the engine's step."""

import numpy as np
import pytest
from helpers import engine_with

from vsearch_core.baselines import make_baseline, view_density_gradient
from vsearch_core.engine import Action, SearchEngine, SearcherView
from vsearch_core.envs.specs import SpecError, make_spec
from vsearch_core.evaluation import evaluate


def act(name, eng, seed=0):
    b = make_baseline(name, seed)
    searcher = SearcherView(eng, oracle=True)
    b.reset(searcher)
    img, pos = eng.observe()
    return b.act(searcher, img, pos, np.ones(eng.num_envs, bool))


@pytest.mark.parametrize("name", ["random", "greedy", "exhaustive", "handcrafted"])
def test_oracle_indicates_on_a_target(name):
    eng = engine_with(targets=[[2, 2]] * 3, start=[2, 2])
    assert act(name, eng)[0] == Action.INDICATE


def test_exhaustive_order_up_right_down_left():
    eng = engine_with(targets=[[9, 9]] * 3, start=[5, 5])
    assert act("exhaustive", eng)[0] == Action.UP
    eng.visited[0, 4, 5] = True
    assert act("exhaustive", eng)[0] == Action.RIGHT
    eng.visited[0, 5, 6] = True
    assert act("exhaustive", eng)[0] == Action.DOWN
    eng.visited[0, 6, 5] = True
    assert act("exhaustive", eng)[0] == Action.LEFT


def test_greedy_only_picks_unvisited_moves():
    eng = engine_with(targets=[[9, 9]] * 3, start=[0, 0])  # UP and LEFT are blocked (stay = visited)
    eng.visited[0, 1, 0] = True
    for seed in range(20):
        assert act("greedy", eng, seed)[0] == Action.RIGHT


def test_handcrafted_moves_towards_bluer():
    img = np.full((1, 64, 64, 3), 255, np.uint8)
    ramp = np.linspace(255, 0, 64).astype(np.uint8)  # whiter left, bluer right
    img[0, :, :, 0] = img[0, :, :, 1] = ramp[None, :]
    g = view_density_gradient(img)
    assert g[0, 1] > 0 and abs(g[0, 0]) < 1e-9
    eng = engine_with(targets=[[9, 9]] * 3, start=[5, 5])
    b = make_baseline("handcrafted", 0)
    searcher = SearcherView(eng, oracle=True)
    b.reset(searcher)
    assert b.act(searcher, img, eng.position, np.ones(1, bool))[0] == Action.RIGHT


def test_handcrafted_is_gaussian_only():
    eng = SearchEngine(make_spec("terrain"), 1)
    with pytest.raises(SpecError):
        make_baseline("handcrafted").reset(SearcherView(eng, oracle=True))
    with pytest.raises(SpecError):
        make_baseline("nope")


def test_exhaustive_is_deterministic_and_succeeds():
    spec = make_spec("gaussian")
    ev = evaluate(spec, make_baseline("exhaustive"), episodes=10, runs=2)
    s = ev.summary()
    assert s["success"]["mean"] == 1.0
    assert all(r.steps >= r.shortest for r in ev.records[0])


def test_a_searcher_view_hides_the_targets_unless_the_oracle_is_granted():
    eng = engine_with(targets=[[2, 2]] * 3, start=[2, 2])
    learned = SearcherView(eng)
    assert not hasattr(learned, "targets") and not hasattr(learned, "found")
    with pytest.raises(PermissionError, match="oracle"):
        learned.target_here()
    assert SearcherView(eng, oracle=True).target_here()[0]
    with pytest.raises(ValueError):  # what a searcher sees is read-only
        learned.visited[0, 0, 0] = True
    assert learned.found_count[0] == 0 and learned.steps[0] == 0


def test_evaluation_grants_the_oracle_only_to_the_baselines():
    from vsearch_core.evaluation import play_episodes

    class Peeking:
        name = "peeking"

        def reset(self, searcher, seed=None):
            pass

        def act(self, searcher, image, position, episode_start):
            return np.where(searcher.target_here(), int(Action.INDICATE), int(Action.UP))

    eng = SearchEngine(make_spec("gaussian"), 1)
    with pytest.raises(PermissionError):
        play_episodes(eng, Peeking(), [3], seed=0)
    (replay,) = play_episodes(eng, make_baseline("exhaustive", 0), [3], seed=0)
    assert replay.success and len(replay.rewards) == replay.steps
