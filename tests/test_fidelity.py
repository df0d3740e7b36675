"""Terrain scenes hold the reference generator's statistics (docs/RULES.md §2.2)."""

from __future__ import annotations

import numpy as np
import pytest

from vsearch_core.envs.specs import fidelity_levels
from vsearch_core.envs.specs import test_levels as held_out_levels
from vsearch_core.experiments.fidelity import (
    REFERENCE,
    Estimate,
    field_correlation,
    pairwise_distance,
    rank_field,
    reference_se,
    terrain_statistics,
)
from vsearch_core.scenes.base import level_rng
from vsearch_core.scenes.noise import fractal_noise

N_LEVELS = 500  # the first 500 of the fidelity block, which nothing else uses


@pytest.fixture(scope="module")
def terrain_stats() -> dict:
    return terrain_statistics(fidelity_levels(N_LEVELS))


def _z(estimate: Estimate, reference: float) -> float:
    per_level_sd = estimate.se * np.sqrt(estimate.n)
    return estimate.z_against(reference, reference_se(per_level_sd))


@pytest.mark.parametrize("lag", [64, 128])
def test_terrain_field_correlation_matches_the_reference(terrain_stats, lag):
    """Within one combined standard error of the reference's 2,000-level figure (0.66 at 64 px, 0.26 at 128 px)."""
    estimate = terrain_stats["field_correlation"][lag]
    assert estimate.n == N_LEVELS
    z = _z(estimate, REFERENCE["terrain"]["field_correlation"][lag])
    assert abs(z) <= 1.0, (lag, estimate, z)


@pytest.mark.parametrize("statistic", ["pairwise_distance", "shortest_path"])
def test_terrain_targets_spread_as_the_reference(terrain_stats, statistic):
    """Mean Manhattan distance between a level's targets (reference 5.04) and mean shortest search path
    (reference 15.52), each within two combined standard errors on 500 levels. The placement rule is the
    reference's; what is left is the noise family's (docs/RULES.md §2.2: 0.15 low in distance over 9,500 levels)."""
    estimate = terrain_stats[statistic]
    assert estimate.n == N_LEVELS
    z = _z(estimate, REFERENCE["terrain"][statistic])
    assert abs(z) <= 2.0, (statistic, estimate, z)


def test_the_old_400px_noise_fails_the_same_check():
    """The check can tell: vsearch's former noise (400 px, lacunarity 2.0, gain 0.45) is far too smooth."""
    values = []
    for level in held_out_levels(40):
        noise = fractal_noise(level_rng("terrain", level, (10, 10)), (640, 640), period=400.0, lacunarity=2.0, gain=0.45)
        values.append(field_correlation(noise, (64,), stride=4)[64])
    old = Estimate.of(values)
    assert _z(old, REFERENCE["terrain"]["field_correlation"][64]) > 3.0, old


def test_field_correlation_is_rank_based_and_exact_on_a_ramp():
    rng = np.random.default_rng(0)
    field = np.cumsum(rng.normal(size=(96, 96)), axis=1) + np.cumsum(rng.normal(size=(96, 96)), axis=0)
    a = field_correlation(field, (8, 16))
    b = field_correlation(np.exp(field / 10.0), (8, 16))  # a monotone transform leaves ranks alone
    assert a == pytest.approx(b, abs=1e-12)
    assert 1.0 > a[8] > a[16] > 0.0
    ramp = np.add.outer(np.arange(64.0), np.arange(64.0))
    assert field_correlation(ramp, (4,))[4] == pytest.approx(1.0, abs=0.03)
    assert field_correlation(field, (8,), stride=2)[8] == pytest.approx(a[8], abs=0.05)
    with pytest.raises(ValueError):
        field_correlation(field, (5,), stride=2)
    assert sorted(rank_field(np.array([[3.0, 1.0], [2.0, 0.5]])).ravel()) == [0, 1, 2, 3]


def test_pairwise_distance_wraps_only_in_yaw():
    cells = [(0, 0), (0, 19), (2, 10)]
    # pairs: (0,0)-(0,19) = 19 or 1 wrapped; (0,0)-(2,10) = 12 (10 either way); (0,19)-(2,10) = 11 or 11
    assert pairwise_distance(cells, 20, wrap_cols=False) == pytest.approx((19 + 12 + 11) / 3)
    assert pairwise_distance(cells, 20, wrap_cols=True) == pytest.approx((1 + 12 + 11) / 3)
    assert pairwise_distance([(1, 1)], 10, False) == 0.0


def test_reference_camera_heights_rebuild_the_transposed_lookup():
    """--reference-camera-heights: cubes take the height at the transposed place (docs/RULES.md §5.3)."""
    from vsearch_core.envs.specs import SpecError, make_spec
    from vsearch_core.scenes.camera import CUBE_LIFT

    level = held_out_levels(1)[0]
    fixed = make_spec("camera").generate(level)
    reference = make_spec("camera", reference_camera_heights=True).generate(level)
    for scene, transposed in ((fixed, False), (reference, True)):
        height = scene.extras["height"]
        for x, y, z in scene.extras["targets_world"]:
            ground = height[int(x), int(y)] if transposed else height[int(y), int(x)]
            assert z - CUBE_LIFT == pytest.approx(float(ground), abs=1e-3)
    assert not make_spec("camera").reference_camera_heights
    assert make_spec("camera", reference_camera_heights=True) != make_spec("camera")
    with pytest.raises(SpecError):
        make_spec("terrain", reference_camera_heights=True)


def test_results_api_carries_standard_errors_and_verdicts(tmp_path):
    """/api/results: the shipped rows keep their standard errors over levels and a verdict per metric."""
    from fastapi.testclient import TestClient

    from server.api.main import create_app
    from server.core.settings import Settings
    from vsearch_core.thesis import shipped_table

    app = create_app(Settings(database_url=f"sqlite:///{tmp_path / 'r.db'}", admin_token="test-admin", runs_dir=tmp_path / "runs"))
    with TestClient(app) as client:
        data = client.get("/api/results").json()
    shipped = {(r["env"], r["agent"]): r for r in shipped_table()["rows"]}
    rows = {(r["env"], r["agent"]): r for r in data["rows"]}
    assert set(shipped) <= set(rows)
    for key, row in rows.items():
        assert set(row["verdicts"]) == {"spl", "success", "length"}
        assert row["verdict"] in ("within", "uncertain", "outside")
        ours = shipped[key]
        for m in ("spl", "success", "length"):
            assert row[m]["mean"] == pytest.approx(ours[m]["ours"]["mean"])
            assert row[m].get("se") == ours[m]["ours"].get("se")
            assert row["verdicts"][m] == ours[m]["verdict"]
        assert row["note"] == ours.get("note", row["note"])
    assert any(row["spl"]["se"] is not None for row in rows.values() if row["kind"] == "baseline")


def test_fidelity_benchmark_prints_the_tables():
    import subprocess
    import sys
    from pathlib import Path

    script = Path(__file__).resolve().parents[1] / "benchmarks" / "fidelity.py"
    out = subprocess.run([sys.executable, str(script), "--levels", "3", "--runs", "1", "--envs", "terrain",
                          "--block-levels", "4"], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    for text in ("field correlation at 64 px", "mean pairwise target distance", "target-row histogram",
                 "| exhaustive |", "start free (reference)", "4 levels of the fidelity block (from 5,000,000,000)"):
        assert text in out.stdout, text


def test_terrain_targets_follow_the_reference_placement_rule():
    """Three distinct pixels drawn uniformly from the tree line; each target's cell is its pixel // 64, two
    targets may share a cell; the start is drawn after them (docs/RULES.md §2.2)."""
    from vsearch_core.scenes.base import VIEW
    from vsearch_core.scenes.terrain import TREE_LINE, terrain_layout

    shared, quantiles = 0, []
    for level in fidelity_levels(60):
        layout = terrain_layout(level)
        px = layout.target_px
        assert len({tuple(p) for p in px}) == 3
        heights = layout.height[px[:, 0], px[:, 1]]
        assert ((heights >= TREE_LINE[0]) & (heights < TREE_LINE[1])).all()
        assert (layout.target_cells == px // VIEW).all()
        shared += len({tuple(c) for c in layout.target_cells}) < 3
        band = np.sort(layout.height[(layout.height >= TREE_LINE[0]) & (layout.height < TREE_LINE[1])])
        quantiles += list(np.searchsorted(band, heights) / band.size)
    assert shared > 0  # duplicate cells are allowed, as in the reference, and do occur
    # uniform over the band's pixels: a target's height ranks uniformly among them (180 draws, sd of the mean 0.02)
    assert abs(np.mean(quantiles) - 0.5) < 0.08 and 0.25 < np.mean(np.asarray(quantiles) < 0.5) < 0.75
