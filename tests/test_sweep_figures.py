"""`vsearch experiment plot` on hand-written trial folders whose figures are known in advance."""

import json

import numpy as np
import pytest
from plots import check_figure

from vsearch_core.envs.specs import SpecError
from vsearch_core.experiments.sweep_figures import caption, plot_sweeps, reference_curve, still_improving

STEPS = list(range(100, 1001, 100))


def write_trial(root, name, config, train_lengths, heldout_lengths=None):
    trial = root / name
    trial.mkdir(parents=True)
    (trial / "config.json").write_text(json.dumps({"total_timesteps": 1000, **config}))
    rows = ["global_step,iteration,episode_length,success"] + [f"{s},{i + 1},{v},1.0" for i, (s, v) in enumerate(zip(STEPS, train_lengths))]
    (trial / "progress.csv").write_text("\n".join(rows) + "\n")
    if heldout_lengths is not None:
        rows = ["global_step,iteration,sampled_spl,sampled_success,sampled_length"]
        rows += [f"{s},{i + 1},0.1,0.5,{v}" for i, (s, v) in enumerate(zip(STEPS, heldout_lengths))]
        (trial / "validation.csv").write_text("\n".join(rows) + "\n")


def test_fig_4_2_reports_the_mean_and_std_over_seeds_and_flags_a_curve_still_improving(tmp_path):
    sweep = tmp_path / "generalization"
    flat = lambda v: [v] * len(STEPS)  # noqa: E731
    write_trial(sweep, "terrain-spatial-gdefault-n500-s1", {"env": "terrain", "agent": "spatial", "seed": 1, "train_levels": 500},
                flat(50), flat(80))
    write_trial(sweep, "terrain-spatial-gdefault-n500-s2", {"env": "terrain", "agent": "spatial", "seed": 2, "train_levels": 500},
                flat(70), flat(100))
    write_trial(sweep, "terrain-temporal-gdefault-nall-s1", {"env": "terrain", "agent": "temporal", "seed": 1, "train_levels": None},
                list(np.linspace(200, 100, len(STEPS))), flat(120))
    written = plot_sweeps([sweep], tmp_path / "figs", smooth_steps=0)
    assert sorted(p.name for p in written) == ["figure-4-2.json", "figure-4-2.png"]
    check_figure(tmp_path / "figs" / "figure-4-2.png", colours=("blue", "orange"))
    summary = json.loads((tmp_path / "figs" / "figure-4-2.json").read_text())
    assert summary["budget"]["seeds_per_cell"] == [1, 2] and summary["budget"]["thesis"]["seeds_per_cell"] == 3
    (n500, unlimited) = summary["cells"]
    assert (n500["cell"], n500["agent"], n500["seeds"]) == (500, "spatial", [1, 2])
    assert n500["train"] == {"final_length": 60.0, "final_length_std": 10.0, "final_success": 1.0, "still_improving": False}
    # held-out length counts a failure at the 1,000-step cap, as training does: 0.5 × 80 + 0.5 × 1,000 and 0.5 × 100 + 500
    assert n500["heldout"] == {"final_length": 545.0, "final_length_std": 5.0, "final_success": 0.5, "still_improving": False}
    assert (unlimited["cell"], unlimited["agent"]) == ("unlimited", "temporal")
    assert unlimited["train"]["still_improving"] is True and unlimited["heldout"]["still_improving"] is False


def test_the_convergence_rule_is_the_declared_three_percent():
    steps = np.linspace(0, 1000, 101)
    assert still_improving(steps, np.where(steps > 900, 96.0, 100.0))  # 4 % lower in the last tenth
    assert not still_improving(steps, np.where(steps > 900, 98.0, 100.0))  # 2 %: flat enough


def test_plot_says_what_to_give_it(tmp_path):
    with pytest.raises(SpecError, match="not a folder"):
        plot_sweeps([tmp_path / "nope"], tmp_path / "figs")
    with pytest.raises(SpecError, match="no trial folders"):
        plot_sweeps([tmp_path], tmp_path / "figs")


def test_the_caption_gives_the_budget_and_what_has_not_finished_or_converged(tmp_path):
    sweep = tmp_path / "scaling"
    write_trial(sweep, "a", {"env": "gaussian", "agent": "spatial", "seed": 1, "grid": 10, "total_timesteps": 3_000_000},
                list(np.linspace(200, 100, len(STEPS))))  # 1,000 of 3M steps, still dropping
    write_trial(sweep, "b", {"env": "gaussian", "agent": "temporal", "seed": 1, "grid": 15, "total_timesteps": 1000}, [80] * 10)
    plot_sweeps([sweep], tmp_path / "figs", smooth_steps=0)
    text = caption(json.loads((tmp_path / "figs" / "figure-4-1.json").read_text()))
    assert text.startswith("Fig. 4.1: size of the search space (gaussian): 0.001M/3M steps per trial × 1 seed(s) per cell "
                           "(the thesis: 25M × 4)")
    assert text.endswith("; still training: 10 spatial; still improving at the end (not converged): 10 spatial")


def test_the_thesis_curve_is_drawn_beside_ours_and_read_where_ours_ends(tmp_path):
    sweep = tmp_path / "scaling"
    trial = sweep / "gaussian-temporal-g10-nall-s1"
    trial.mkdir(parents=True)
    (trial / "config.json").write_text(json.dumps({"env": "gaussian", "agent": "temporal", "seed": 1, "grid": 10,
                                                   "total_timesteps": 3_000_000}))
    steps = [65536 * i for i in range(1, 9)]  # to 524,288, the end of the authors' second 262,144-step window
    (trial / "progress.csv").write_text("global_step,iteration,episode_length,success\n"
                                        + "".join(f"{s},{i + 1},500,0.8\n" for i, s in enumerate(steps)))
    plot_sweeps([sweep], tmp_path / "figs", smooth_steps=0)
    (cell,) = json.loads((tmp_path / "figs" / "figure-4-1.json").read_text())["cells"]
    # the authors' four 10x10 temporal runs averaged 735.62 steps (success 0.5...) over that window
    assert cell["thesis_train"]["at_steps"] == 524288 and cell["thesis_train"]["seeds"] == 4
    assert cell["thesis_train"]["length"] == pytest.approx(735.62)
    ref = reference_curve("figure-4-1", 10, "temporal", 524288)
    assert list(ref["step"]) == [262144, 524288]  # drawn only to the budget's experience, not to their 25M
    # read between two windows where a trial ends between them: at 3M, between 2,883,584 and 3,145,728
    ref = reference_curve("figure-4-1", 10, "temporal", 3_000_000)
    assert list(ref["step"][-2:]) == [2883584, 3145728]
    assert reference_curve("figure-4-2", None, "spatial", 3_000_000)["seeds"][0] == 3  # the unlimited terrain cell
    check_figure(tmp_path / "figs" / "figure-4-1.png", colours=("blue",))


def test_the_reference_table_is_the_mean_and_std_over_the_authors_seeds():
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "scripts" / "reference_sweeps.py"
    spec = importlib.util.spec_from_file_location("reference_sweeps", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    row = lambda experiment, setting, seed, length: {"experiment": experiment, "env": "gaussian", "setting": setting,  # noqa: E731
                                                      "agent": "spatial", "seed": seed, "step": "262144",
                                                      "length": length, "success": "1.0"}
    out = module.aggregate([row("scaling", "15", 0, "100"), row("scaling", "15", 1, "200"),
                            row("generalization", "null", 0, "50"), row("table", "", 0, "70")])
    assert [(r["figure"], r["cell"], r["seeds"], r["length_mean"], r["length_std"]) for r in out] == [
        ("figure-4-1", "15", 2, 150.0, 50.0), ("figure-4-2", "unlimited", 1, 50.0, 0.0)]


def test_a_trial_that_ran_other_settings_than_its_recipe_holds_now_is_named(tmp_path):
    """A recipe changed after a cell's trial ran (Fig. 4.1's temporal cells predate target_kl): the JSON
    names the trial and each setting, the trial's value beside the recipe's, and the caption says so."""
    recipe = tmp_path / "gaussian_temporal.toml"
    recipe.write_text('[config]\nenv = "gaussian"\nagent = "temporal"\ntotal_timesteps = 8_000_000\n'
                      'num_steps = 128\ntarget_kl = 0.05\n')
    sweep = tmp_path / "scaling"
    common = {"env": "gaussian", "agent": "temporal", "seed": 1, "num_steps": 128, "recipe": str(recipe)}
    write_trial(sweep, "old-g10", {**common, "grid": 10, "target_kl": None}, [80] * 10)
    write_trial(sweep, "new-g15", {**common, "grid": 15, "target_kl": 0.05}, [80] * 10)
    plot_sweeps([sweep], tmp_path / "figs", smooth_steps=0)
    summary = json.loads((tmp_path / "figs" / "figure-4-1.json").read_text())
    g10, g15 = summary["cells"]
    assert g10["unlike_recipe"] == {"old-g10": {"target_kl": [None, 0.05]}}, "the budget and the cell are the sweep's"
    assert "unlike_recipe" not in g15
    assert caption(summary).endswith("; ran with other target_kl than its recipe holds now: 10 temporal")
