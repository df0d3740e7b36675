"""The rules of docs/RULES.md §1, checked term by term on hand-made cases."""

import numpy as np
import pytest
from helpers import engine_with

from vsearch_core.engine import Action, SearchEngine, move_distance
from vsearch_core.envs.specs import SpecError, make_spec

U, D, L, R, I = (int(a) for a in Action)


def step1(eng, action):
    return eng.step(np.array([action]))


def test_reward_time_penalty_only_when_revisiting_away_from_target():
    eng = engine_with(targets=[[0, 9], [0, 9], [0, 9]], start=[5, 5])
    step1(eng, L)  # new cell, further away: only e
    res = step1(eng, R)  # back to the start: visited, closer to the target -> d only
    assert res.reward[0] == pytest.approx(-0.01 + 0.005, abs=1e-6)
    res = step1(eng, L)  # visited, further: nothing but the penalty
    assert res.reward[0] == pytest.approx(-0.01, abs=1e-6)


def test_reward_explore_and_closer_terms():
    eng = engine_with(targets=[[0, 9], [9, 0], [9, 9]], start=[5, 5])
    # nearest from (5,5) is (9,9) at 8; UP goes away from it: e only
    assert step1(eng, U).reward[0] == pytest.approx(-0.01 + 0.005, abs=1e-6)
    # nearest from (4,5) is now (0,9) at 8; DOWN goes away from it and (5,5) is visited
    assert step1(eng, D).reward[0] == pytest.approx(-0.01, abs=1e-6)
    # nearest from (5,5) is (9,9); RIGHT is closer and new: d + e
    assert step1(eng, R).reward[0] == pytest.approx(-0.01 + 0.005 + 0.005, abs=1e-6)


def test_closer_bonus_with_tied_nearest_targets():
    eng = engine_with(targets=[[0, 5], [9, 5], [9, 5]], start=[4, 5])  # (0,5) at 4, (9,5) at 5
    assert step1(eng, U).reward[0] == pytest.approx(-0.01 + 0.01, abs=1e-6)
    eng = engine_with(targets=[[1, 5], [9, 5], [9, 5]], start=[5, 5])  # tie at 4: either way is closer
    assert step1(eng, D).reward[0] == pytest.approx(-0.01 + 0.01, abs=1e-6)


def test_closer_bonus_ignores_found_targets():
    eng = engine_with(targets=[[5, 5], [0, 5], [0, 5]], start=[5, 5])
    step1(eng, I)  # finds (5,5); the nearest unfound is now (0,5)
    assert step1(eng, D).reward[0] == pytest.approx(-0.01 + 0.005, abs=1e-6)  # e only, away from (0,5)


def test_indicate_finds_every_target_in_the_cell_and_earns_h():
    eng = engine_with(targets=[[3, 3], [3, 3], [7, 7]], start=[3, 3])
    res = step1(eng, I)
    assert res.found_now[0] == 2
    assert res.reward[0] == pytest.approx(2 - 0.01, abs=1e-6)  # INDICATE never earns e or d
    assert eng.found[0].tolist() == [True, True, False]
    res = step1(eng, I)  # nothing left here
    assert res.found_now[0] == 0 and res.reward[0] == pytest.approx(-0.01, abs=1e-6)
    assert not res.terminated[0]


def test_indicate_elsewhere_finds_nothing_and_counts_a_step():
    eng = engine_with(targets=[[0, 0], [0, 0], [0, 0]], start=[0, 1])
    res = step1(eng, I)
    assert res.found_now[0] == 0 and eng.steps[0] == 1


def test_termination_when_all_found():
    eng = engine_with(targets=[[1, 1], [1, 2], [1, 2]], start=[1, 1])
    assert not step1(eng, I).terminated[0]
    step1(eng, R)
    res = step1(eng, I)
    assert res.terminated[0] and not res.truncated[0]
    assert res.reward[0] == pytest.approx(2 - 0.01, abs=1e-6)


def test_boundary_moves_keep_position_and_cost_a_step():
    eng = engine_with(targets=[[9, 9]] * 3, start=[0, 0])
    res = step1(eng, U)
    assert eng.position[0].tolist() == [0, 0] and eng.steps[0] == 1
    assert res.reward[0] == pytest.approx(-0.01, abs=1e-6)  # no e: the cell was visited
    step1(eng, L)
    assert eng.position[0].tolist() == [0, 0] and eng.steps[0] == 2


def test_camera_yaw_wraps_and_pitch_does_not():
    eng = engine_with(targets=[[5, 10]] * 3, start=[0, 0], env="camera")
    step1(eng, L)
    assert eng.position[0].tolist() == [0, 19]
    step1(eng, R)
    assert eng.position[0].tolist() == [0, 0]
    step1(eng, U)
    assert eng.position[0].tolist() == [0, 0]
    for _ in range(12):
        step1(eng, D)
    assert eng.position[0].tolist() == [9, 0]


def test_wrap_aware_distance_gives_closer_bonus_across_the_seam():
    eng = engine_with(targets=[[0, 18]] * 3, start=[0, 1], env="camera")
    res = step1(eng, L)  # 1 -> 0 is closer to 18 through the seam (3 -> 2)
    assert res.reward[0] == pytest.approx(-0.01 + 0.005 + 0.005, abs=1e-6)
    assert move_distance(np.array([0, 0]), np.array([0, 19]), 20, True) == 1
    assert move_distance(np.array([0, 0]), np.array([0, 19]), 20, False) == 19


def test_truncation_at_1000_steps():
    eng = engine_with(targets=[[9, 9]] * 3, start=[0, 0])
    for _ in range(999):
        res = step1(eng, U)
        assert not res.truncated[0]
    res = step1(eng, U)
    assert res.truncated[0] and not res.terminated[0] and eng.steps[0] == 1000


def test_bad_actions_are_rejected():
    eng = SearchEngine(make_spec("gaussian"), 2)
    eng.reset(levels=[0, 1])
    with pytest.raises(SpecError):
        eng.step(np.array([0, 5]))
    with pytest.raises(SpecError):
        eng.step(np.array([0]))
    with pytest.raises(SpecError):
        eng.step(np.array([0.5, 1.0]))


def test_batched_engine_matches_single_engines():
    spec = make_spec("gaussian")
    levels = [3, 4, 5, 6]
    batch = SearchEngine(spec, 4)
    singles = [SearchEngine(spec, 1) for _ in levels]
    img_b, _ = batch.reset(levels=levels)
    for s, lv in zip(singles, levels):
        s.reset(levels=[lv])
    rng = np.random.default_rng(0)
    for _ in range(50):
        a = rng.integers(0, 5, size=4)
        rb = batch.step(a)
        for i, s in enumerate(singles):
            rs = s.step(a[i : i + 1])
            assert np.array_equal(rb.image[i], rs.image[0])
            assert rb.reward[i] == rs.reward[0]
            assert np.array_equal(rb.position[i], rs.position[0])


def test_reset_mask_only_restarts_selected_episodes():
    eng = SearchEngine(make_spec("gaussian"), 3)
    eng.reset(levels=[1, 2, 3])
    eng.step(np.array([1, 1, 1]))
    eng.reset(levels=[9], mask=np.array([False, True, False]))
    assert eng.steps.tolist() == [1, 0, 1] and eng.level.tolist() == [1, 9, 3]


def test_negative_and_bad_levels_are_rejected():
    eng = SearchEngine(make_spec("gaussian"), 1)
    with pytest.raises(SpecError, match=">= 0"):
        eng.reset(levels=[-1])
    with pytest.raises(SpecError):
        make_spec("nope")
    with pytest.raises(SpecError):
        make_spec("gaussian", 1)
    with pytest.raises(SpecError):
        make_spec("camera", 12)


def test_pool_reuses_cached_scene_pixels():
    spec = make_spec("gaussian")
    eng = SearchEngine(spec, 1, pool_capacity=2)
    img0, _ = eng.reset(levels=[11])
    eng.reset(levels=[12])
    eng.reset(levels=[13])  # evicts 11
    img1, _ = eng.reset(levels=[11])
    assert np.array_equal(img0, img1)


def test_training_levels_stay_in_range_and_never_hit_test_levels():
    eng = SearchEngine(make_spec("gaussian"), 8, train_levels=5, seed=0, pool_capacity=16)
    for _ in range(5):
        eng.reset()
        assert ((eng.level >= 0) & (eng.level < 5)).all()
