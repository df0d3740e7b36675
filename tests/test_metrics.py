"""SPL with the exact shortest path, on cases worked out by hand."""

import math

import pytest

from vsearch_core.metrics import RunMetrics, run_metrics, shortest_search_length, spl_term, summarise


def test_shortest_path_single_target():
    # 3 moves + 1 INDICATE
    assert shortest_search_length([0, 0], [[1, 2]] * 3, (10, 10), False) == 4


def test_shortest_path_target_at_start():
    assert shortest_search_length([4, 4], [[4, 4], [4, 4], [4, 4]], (10, 10), False) == 1


def test_shortest_path_picks_best_order_from_fixed_start():
    # start (0,0); targets (0,5), (0,1), (0,9): best order 1,5,9 = 9 moves + 3 INDICATE
    assert shortest_search_length([0, 0], [[0, 5], [0, 1], [0, 9]], (10, 10), False) == 12
    # start in the middle (0,5): targets (0,0) and (0,9): 5 + 9 = 14 moves (go to 9 first: 4 + 9 = 13)
    assert shortest_search_length([0, 5], [[0, 0], [0, 9], [0, 9]], (10, 10), False) == 13 + 2


def test_shortest_path_uses_yaw_wrap():
    # camera: from yaw 0 to 19 is one move through the seam
    assert shortest_search_length([0, 0], [[0, 19]] * 3, (10, 20), True) == 2
    assert shortest_search_length([0, 0], [[0, 19]] * 3, (10, 20), False) == 20


def test_spl_terms():
    assert spl_term(True, 10, 5) == 0.5
    assert spl_term(True, 3, 5) == 1.0  # max(p, l) guards against l > p
    assert spl_term(False, 10, 5) == 0.0


def test_run_metrics_length_counts_successes_only():
    m = run_metrics([True, False, True], [10, 1000, 30], [5, 7, 15])
    assert m.success == pytest.approx(2 / 3)
    assert m.length == 20
    assert m.spl == pytest.approx((0.5 + 0 + 0.5) / 3)
    assert math.isnan(run_metrics([False], [1000], [4]).length)


def test_summarise_mean_and_population_std():
    s = summarise([RunMetrics(0.2, 1.0, 80.0), RunMetrics(0.4, 1.0, 90.0)])
    assert s["spl"]["mean"] == pytest.approx(0.3) and s["spl"]["std"] == pytest.approx(0.1)
    assert s["length"]["mean"] == pytest.approx(85.0)
