"""Scene and baseline statistics of each env beside the reference generator's (the independent fidelity check's figures).

Run `python benchmarks/fidelity.py --levels 300` (test-range levels; the reference figures
came from 2,000 of them). First, terrain's target statistics (pairwise distance, shortest
path, field correlation) on the 2,000 levels of the fidelity block, which no split uses
(`--block-levels`). Then, for each env, it prints target-row and target-column histograms,
the mean pairwise target distance, the mean shortest search path and the baselines'
lengths, beside the reference's figures and vsearch's figures before the noise was refitted, with the
ratio ours / reference. Camera also gets the two generator variants whose effects
docs/RULES.md §5 lists: the reference's transposed cube heights, and no visibility
redraw; and the SPL of exhaustive under the reference's SPL rules (§5.1, §5.2).
`--json` prints one JSON object instead.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import shlex
import sys
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run from a checkout without installing

from vsearch_core.engine import ScenePool, move_distance  # noqa: E402
from vsearch_core.envs.specs import FIDELITY_LEVEL_START, fidelity_levels, make_spec, test_levels  # noqa: E402
from vsearch_core.evaluation import evaluate  # noqa: E402
from vsearch_core.experiments.fidelity import (  # noqa: E402
    BEFORE,
    REFERENCE,
    Estimate,
    reference_se,
    target_statistics,
    terrain_statistics,
)
from vsearch_core.generated import markdown_header  # noqa: E402
from vsearch_core.policies import make_policy  # noqa: E402
from vsearch_core.thesis import TABLE_4_1, thesis_steps  # noqa: E402

BASELINE_NAMES = ("random", "greedy", "exhaustive")


def free_start_shortest(start, cells, grid, wrap_cols: bool) -> int:
    """The reference code's shortest path: the start is one more point of the tour, in any order."""
    cells = np.unique(np.asarray(cells, dtype=np.int64).reshape(-1, 2), axis=0)
    points = np.vstack([np.asarray(start, dtype=np.int64)[None], cells])
    best = min(
        int(move_distance(points[list(order)][:-1], points[list(order)][1:], grid[1], wrap_cols).sum())
        for order in itertools.permutations(range(len(points)))
    )
    return best + len(cells)


def spl_under(records, shortest_of) -> float:
    values = []
    for r in records:
        short = shortest_of(r)
        values.append(short / max(r.steps, short) if r.success else 0.0)
    return float(np.mean(values))


def baseline_rows(spec, levels, runs, pool, names=BASELINE_NAMES) -> dict:
    """Length (mean ± std over runs, SE over levels), success and SPL of each baseline."""
    out = {}
    for name in names:
        evaluation = evaluate(spec, make_policy(name, spec), levels=levels, runs=runs, pool=pool)
        summary = evaluation.summary(level_uncertainty=True)
        out[name] = {m: summary[m] for m in ("spl", "success", "length")}
        out[name]["records"] = evaluation.records
    return out


def spl_rules(spec, records) -> dict:
    """Exhaustive's SPL under vsearch's rules and under the reference's (§5.1, §5.2)."""
    flat = [r for run in records for r in run]
    grid = spec.grid
    out = {
        "vsearch": spl_under(flat, lambda r: r.shortest),
        "free_start": spl_under(flat, lambda r: free_start_shortest(r.positions[0], r.target_cells, grid, spec.wrap_cols)),
    }
    if spec.wrap_cols:
        from vsearch_core.metrics import shortest_search_length

        out["no_wrap"] = spl_under(flat, lambda r: shortest_search_length(r.positions[0], r.target_cells, grid, False))
        out["reference_rules"] = spl_under(flat, lambda r: free_start_shortest(r.positions[0], r.target_cells, grid, False))
    return out


def closer_flag_disagreement(spec, records) -> dict:
    """How often the reward's d term (closer to the nearest unfound target) changes without yaw wrap.

    Replays each episode's positions: a target is unfound at step t until the INDICATE in
    its cell that found it (docs/RULES.md §5.2).
    """
    w = spec.grid[1]
    moves = differ = 0
    for r in records:
        pos = np.asarray(r.positions, dtype=np.int64)
        cells = np.asarray(r.target_cells, dtype=np.int64)
        found_at = np.full(len(cells), 10**9)
        for step in sorted(set(r.found_steps)):
            here = (cells == pos[step]).all(axis=1)
            found_at[here & (found_at > step)] = step
        for t in range(1, r.steps + 1):
            if r.actions[t - 1] == 4:  # INDICATE does not move
                continue
            unfound = cells[found_at >= t]
            if unfound.size == 0:
                continue
            flags = []
            for wrap in (True, False):
                before = move_distance(pos[t - 1][None], unfound, w, wrap).min()
                after = move_distance(pos[t][None], unfound, w, wrap).min()
                flags.append(after < before)
            moves += 1
            differ += flags[0] != flags[1]
    return {"moves": moves, "differ": differ}


@contextmanager
def no_visibility_redraw():
    """Camera cubes are kept where first drawn, however little of them shows (the reference's rule)."""
    from vsearch_core.scenes import camera

    saved = camera.MIN_VISIBLE_PX
    camera.MIN_VISIBLE_PX = 0
    try:
        yield
    finally:
        camera.MIN_VISIBLE_PX = saved


def scene_pass(spec, levels) -> tuple[ScenePool, dict]:
    pool = ScenePool(spec, len(levels) + 1)
    t0 = time.perf_counter()
    for level in levels:
        pool.release(pool.acquire(level))
    scenes = {level: pool.scene(level) for level in levels}
    return pool, {"scenes": scenes, "seconds": time.perf_counter() - t0}


def camera_visibility(scenes) -> dict:
    """How many of each level's cubes show fewer than 4 own pixels in their cell's view."""
    from vsearch_core.scenes import camera

    low = 0
    total = 0
    for scene in scenes.values():
        rays, _, _, _ = camera._view_geometry(scene.grid)
        h, w = scene.grid
        for r, c in scene.target_cells:
            view = scene.views[r, c].reshape(-1, 3)
            red = (view[:, 0] >= 200) & (view[:, 1] <= 60) & (view[:, 2] <= 60)
            total += 1
            low += int(red.sum() < camera.MIN_VISIBLE_PX)
    return {"targets": total, "under_4px": low}


def measure_env(env: str, levels, runs: int, variants: bool, log) -> dict:
    spec = make_spec(env)
    result: dict = {"env": env, "levels": len(levels), "runs": runs}
    if env == "terrain":
        log(f"{env}: field statistics")
        stats = terrain_statistics(levels)
        result["field_correlation"] = stats["field_correlation"]
    log(f"{env}: scenes")
    pool, built = scene_pass(spec, levels)
    stats_t = target_statistics(spec, levels, scenes=built["scenes"])
    result.update({k: v for k, v in stats_t.items() if k != "per_level_pairwise"})
    result["scene_seconds"] = built["seconds"]
    log(f"{env}: baselines")
    names = BASELINE_NAMES + (("handcrafted",) if env == "gaussian" else ())
    result["baselines"] = baseline_rows(spec, levels, runs, pool, names)
    result["spl_rules"] = spl_rules(spec, result["baselines"]["exhaustive"]["records"])
    default_cells = {lv: sc.target_cells for lv, sc in built["scenes"].items()}
    if spec.wrap_cols:
        result["closer_flag"] = {name: closer_flag_disagreement(spec, result["baselines"][name]["records"][0])
                                 for name in ("random", "exhaustive")}
    del pool, built
    if env == "camera" and variants:
        exhaustive = result["baselines"]["exhaustive"]["records"]
        variants_out = {}
        for name in ("reference_heights", "no_visibility_redraw"):
            log(f"{env}: variant {name}")
            vspec = make_spec("camera", reference_camera_heights=(name == "reference_heights"))
            if name == "no_visibility_redraw":
                with no_visibility_redraw():
                    vpool, vbuilt = scene_pass(vspec, levels)
            else:
                vpool, vbuilt = scene_pass(vspec, levels)
            vstats = target_statistics(vspec, levels, scenes=vbuilt["scenes"])
            vbase = baseline_rows(vspec, levels, 1, vpool, ("exhaustive",))["exhaustive"]
            # paired over the same levels: exhaustive's first run here against run 1 of the default scenes
            diffs = [a.steps - b.steps for a, b in zip(vbase["records"][0], exhaustive[0])]
            moved = moved_cells(default_cells, {lv: sc.target_cells for lv, sc in vbuilt["scenes"].items()})
            variants_out[name] = {
                "row_histogram": vstats["row_histogram"],
                "pairwise_distance": vstats["pairwise_distance"],
                "shortest_path": vstats["shortest_path"],
                "exhaustive_length": {k: vbase["length"][k] for k in ("mean", "se")},
                "exhaustive_spl": vbase["spl"]["mean"],
                "exhaustive_steps_minus_default": Estimate.of(diffs),
                "visibility": camera_visibility(vbuilt["scenes"]),
                "moved_target_cells": moved,
            }
            del vpool, vbuilt
        result["variants"] = variants_out
    for b in result["baselines"].values():
        b.pop("records", None)
    return result


def moved_cells(default: dict, variant: dict) -> float:
    """Fraction of target cells of the variant that are not among the level's default target cells."""
    moved = total = 0
    for level, cells in variant.items():
        left = [tuple(c) for c in default[level]]
        for c in map(tuple, cells):
            total += 1
            if c in left:
                left.remove(c)
            else:
                moved += 1
    return moved / total if total else float("nan")


def _est(e: Estimate, digits=2) -> str:
    return f"{e.mean:.{digits}f} ± {e.se:.{digits}f}"


def _num(x, digits: int, missing: str = "–") -> str:
    return missing if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.{digits}f}"


def _ratio(ours: float, ref: float | None) -> str:
    return "" if ref in (None, 0) else f"{ours / ref:.3f}"


def _hist(counts) -> str:
    counts = np.asarray(counts)
    return " ".join(f"{c / counts.sum():.2f}" for c in counts)


def print_env(r: dict) -> None:
    env = r["env"]
    ref, before = REFERENCE.get(env, {}), BEFORE.get(env, {})
    print(f"\n## {env}: {r['levels']} test-range levels (baselines × {r['runs']} runs)\n")
    print("| statistic | vsearch now (mean ± SE) | reference (independent check) | ratio now/ref | z vs ref | vsearch before (independent check) |")
    print("|---|---|---|---|---|---|")

    def line(name, est: Estimate, ref_v, before_v, digits=2):
        z = "" if ref_v is None else f"{est.z_against(ref_v, reference_se(est.se * math.sqrt(est.n))):+.1f}"
        print(f"| {name} | {_est(est, digits)} | {'' if ref_v is None else ref_v} | {_ratio(est.mean, ref_v)} | {z} | {'' if before_v is None else before_v} |")

    for lag, est in r.get("field_correlation", {}).items():
        line(f"field correlation at {lag} px (Spearman)", est, ref.get("field_correlation", {}).get(lag), before.get("field_correlation", {}).get(lag), 3)
    line("mean pairwise target distance", r["pairwise_distance"], ref.get("pairwise_distance"), before.get("pairwise_distance"))
    line("mean shortest search path", r["shortest_path"], ref.get("shortest_path"), before.get("shortest_path"))
    rows = np.asarray(r["row_histogram"])
    if env == "camera":
        frac = rows[0] / rows.sum()
        print(f"| targets in pitch row 0 | {frac:.3f} | {ref['pitch_row0_fraction']} | {_ratio(frac, ref['pitch_row0_fraction'])} | | {before['pitch_row0_fraction']} |")
    print(f"\ntarget-row histogram (fraction per row 0..{rows.size - 1}): {_hist(rows)}")
    print(f"target-column histogram (fraction per column): {_hist(r['col_histogram'])}")

    print("\n| baseline | length (steps) ± std over runs [SE over levels] | thesis steps (length − 1) | ratio | success | SPL |")
    print("|---|---|---|---|---|---|")
    for name, b in r["baselines"].items():
        thesis = TABLE_4_1.get(env, {}).get(name)
        t_steps = None if thesis is None else thesis_steps(thesis[4])
        L = b["length"]
        extra = ""
        if env == "terrain" and name == "exhaustive":
            lo, hi = REFERENCE["terrain"]["exhaustive_length_runs"]
            extra = f" (reference code, 20–30 runs: {lo}–{hi})"
        ratio = "" if L["mean"] is None else _ratio(L["mean"], t_steps)
        print(f"| {name} | {_num(L['mean'], 1)} ± {_num(L['std'], 1)} [{_num(L['se'], 1)}] | {_num(t_steps, 1, '')}{extra} | "
              f"{ratio} | {_num(b['success']['mean'], 3)} | {_num(b['spl']['mean'], 3)} |")
    s = r["spl_rules"]
    text = f"exhaustive SPL, vsearch rules {s['vsearch']:.3f}; start free (reference) {s['free_start']:.3f}"
    if "no_wrap" in s:
        text += f"; no yaw wrap {s['no_wrap']:.3f}; both reference rules {s['reference_rules']:.3f}"
    print(f"\n{text}")
    for name, c in r.get("closer_flag", {}).items():
        print(f"reward's d term without yaw wrap differs on {c['differ']} of {c['moves']} moves "
              f"({c['differ'] / max(c['moves'], 1):.3f}) of {name}, run 1")
    for name, v in r.get("variants", {}).items():
        vr = np.asarray(v["row_histogram"])
        print(f"\nvariant {name}: pitch row 0 {vr[0] / vr.sum():.3f}; rows {_hist(vr)}; pairwise {_est(v['pairwise_distance'])}; "
              f"shortest {_est(v['shortest_path'])}; exhaustive length {_num(v['exhaustive_length']['mean'], 1)} "
              f"[{_num(v['exhaustive_length']['se'], 1)}], SPL {v['exhaustive_spl']:.3f}; exhaustive steps minus default, "
              f"paired: {_est(v['exhaustive_steps_minus_default'], 1)}; cubes under 4 px in their cell: "
              f"{v['visibility']['under_4px']} of {v['visibility']['targets']}; target cells moved from the default scenes: "
              f"{v['moved_target_cells']:.2f}")
    print(f"\n(scene generation {r['scene_seconds']:.0f} s for {r['levels']} levels)")


def terrain_block(n: int, log) -> dict:
    """Terrain's target statistics on the first n levels of the fidelity block (no split uses it)."""
    log(f"terrain: {n} levels of the fidelity block")
    t0 = time.perf_counter()
    stats = terrain_statistics(fidelity_levels(n))
    return {"levels": n, "start": FIDELITY_LEVEL_START, "seconds": time.perf_counter() - t0,
            **{k: stats[k] for k in ("pairwise_distance", "shortest_path", "field_correlation")}}


def print_block(b: dict) -> None:
    ref = REFERENCE["terrain"]
    print(f"\n## terrain: {b['levels']:,} levels of the fidelity block (from {b['start']:,}), beside the reference's 2,000\n")
    print("| statistic | vsearch (mean ± SE) | reference | ratio | z vs ref |")
    print("|---|---|---|---|---|")
    rows = [(f"field correlation at {lag} px (Spearman)", est, ref["field_correlation"][lag], 3)
            for lag, est in b["field_correlation"].items()]
    rows += [("mean pairwise target distance", b["pairwise_distance"], ref["pairwise_distance"], 3),
             ("mean shortest search path", b["shortest_path"], ref["shortest_path"], 2)]
    for name, est, ref_v, digits in rows:
        z = est.z_against(ref_v, reference_se(est.se * math.sqrt(est.n)))
        print(f"| {name} | {_est(est, digits)} | {ref_v} | {_ratio(est.mean, ref_v)} | {z:+.1f} |")
    print(f"\n({b['seconds']:.0f} s: the generator's draws only, nothing painted)")


def _jsonable(x):
    if isinstance(x, Estimate):
        return {"mean": x.mean, "se": x.se, "n": x.n}
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, (np.integer, np.floating)):
        return x.item()
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    return x


def arguments() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--levels", type=int, default=300, help="test-range levels per env (300 or more)")
    parser.add_argument("--runs", type=int, default=3, help="baseline runs (policy seeds)")
    parser.add_argument("--envs", nargs="+", default=["gaussian", "terrain", "camera"], choices=["gaussian", "terrain", "camera"])
    parser.add_argument("--no-variants", action="store_true", help="skip the camera generator variants")
    parser.add_argument("--block-levels", type=int, default=2000,
                        help="terrain target statistics on this many levels of the fidelity block (0: skip; at most 2,000)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    return parser


def main() -> None:
    args = arguments().parse_args()
    levels = test_levels(args.levels)
    log = lambda msg: print(f"[{time.strftime('%H:%M:%S')}] {msg}", file=sys.stderr, flush=True)  # noqa: E731
    block = terrain_block(args.block_levels, log) if args.block_levels and "terrain" in args.envs else None
    results = [measure_env(env, levels, args.runs, not args.no_variants, log) for env in args.envs]
    if args.json:
        print(json.dumps(_jsonable({"envs": results, "fidelity_block": block})))
        return
    # its standard output is vsearch_core/experiments/results/fidelity-300-levels.md: say so there
    print(markdown_header(f"`{shlex.join(['python', 'benchmarks/fidelity.py', *sys.argv[1:]])}` (its standard output)"), end="")
    print(f"# Fidelity: vsearch's scenes beside the reference generator's ({args.levels} levels per env)")
    print("\nReference and 'before' figures: the independent fidelity check, which ran the reference code's "
          "generators headless, 2,000 test-range levels each.")
    print("z: (now − reference) / combined SE; the reference's SE includes its two-decimal rounding.")
    if block is not None:
        print_block(block)
    for r in results:
        print_env(r)


if __name__ == "__main__":
    main()
