"""A Table 4.1 agent row over its training seeds: each seed's figures, their mean ± std, and the seed that ships.

A row's seeds are independent runs of one recipe (`campaign/recipes/ENV_AGENT.toml`) that
differ only in `--seed`. The thesis's ± is over training seeds, so a row reports the mean and
std over its seeds of each seed's own figure. Which seed ships is fixed before the seeds finish
(docs/RULES.md §4.5, campaign/README): the shortest mean length on the validation levels among
the seeds with the bar's success. Everything here is chosen on validation levels; the test
levels are played only by `ship_row`, once the row is final.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from ..envs.specs import (
    NUM_FRESH_LEVELS,
    NUM_TEST_LEVELS,
    NUM_TEST_RUNS,
    SpecError,
    fresh_levels,
    make_spec,
    test_levels,
)
from ..evaluation import Evaluation
from ..metrics import mean_std
from .campaign import (
    BAR_BASELINE,
    SHIPPED_DIR,
    _exclusive,
    bar_merit,
    run_status,
    ship,
    validation_score,
    write_readme_table,
)

ROW_SEEDS = 3  # the thesis's Table 4.1 rows are over 3 training seeds
SEED_VALIDATION_EPISODES = 300  # the shipping rule's validation levels (campaign/README)
# config keys that may differ between seeds of one recipe
_PER_SEED = {"seed", "init_from"}
METRICS = ("spl", "success", "length")


def over_seeds(cells: Sequence[dict], episodes: int) -> dict:
    """One Table 4.1 cell from each seed's test cell: the mean and std over seeds (the thesis's ±),
    and the standard error of that mean as docs/RULES.md §4.3 forms the thesis's own: the seeds'
    spread over √n and the levels' (their mean per-level sd over √levels)."""
    spread = mean_std([c["mean"] for c in cells])
    levels_sd = [c["sd_levels"] for c in cells if c.get("sd_levels") is not None]
    if spread["mean"] is None or not levels_sd:
        return {**spread, "se": None, "sd_levels": None}
    sd_levels = float(np.mean(levels_sd))
    # a length counts the levels won, which can be fewer than the levels played
    n_levels = min((c["n_levels"] for c in cells if c.get("n_levels")), default=episodes)
    se = math.sqrt(spread["std"] ** 2 / spread["n"] + sd_levels**2 / n_levels)
    return {**spread, "se": se, "sd_levels": sd_levels, "n_levels": n_levels, "n_seeds": spread["n"]}


def budget_steps(config: dict) -> int:
    """The steps a run's training ends at: whole iterations of its batch, so 8M steps of 1,024-step
    batches end at 7,999,488."""
    from ..agents.config import PPOConfig

    ppo = PPOConfig.from_dict(config)
    return ppo.num_iterations * ppo.batch_size


def check_row(run_dirs: Sequence[str | Path]) -> list:
    """The runs' statuses, after checking they are one row's seeds: the same env, agent and
    recipe, every PPO setting equal but the seed, and no seed twice."""
    if not run_dirs:
        raise SpecError("name a row's seed runs, e.g. campaign/gaussian_spatial_s21 campaign/gaussian_spatial_s22")
    statuses = [run_status(r) for r in run_dirs]
    configs = [json.loads((s.run_dir / "config.json").read_text()) for s in statuses]
    first = configs[0]
    for status, config in zip(statuses[1:], configs[1:]):
        differ = sorted(k for k in set(first) | set(config) if k not in _PER_SEED and first.get(k) != config.get(k))
        if differ:
            raise SpecError(f"{status.run_dir} is not a seed of {statuses[0].run_dir}'s recipe: "
                            f"{', '.join(f'{k} {first.get(k)!r} against {config.get(k)!r}' for k in differ)}")
    seeds = [s.seed for s in statuses]
    if len(set(seeds)) != len(seeds):
        raise SpecError(f"a seed is named twice: {seeds}")
    if any(c.get("init_from") for c in configs):
        raise SpecError("a row's seeds train from scratch; "
                        + ", ".join(str(s.run_dir) for s, c in zip(statuses, configs) if c.get("init_from"))
                        + " is warm-started (--init-from)")
    return statuses


def seed_files(run: Path) -> list[str]:
    """A seed's files to score by default: its best validation weights and its latest ones (agent.pt,
    the weights at its budget, once it is final; checkpoint.pt while it trains)."""
    latest = "agent.pt" if (run / "agent.pt").is_file() else "checkpoint.pt"
    return ["best.pt", latest]


def score_row(run_dirs: Sequence[str | Path], *, candidates: Sequence[str] | None = None,
              validation_episodes: int = SEED_VALIDATION_EPISODES,
              on_scored: Callable[[], None] | None = None) -> dict:
    """Score each seed's candidate files on the same validation levels (sampled play, one run).

    Each seed stands by its best candidate in the rule's order (`campaign.bar_merit`), and the row's
    figures are the mean ± std of those over the seeds. The seed that ships is the best of
    them in the same order, if any has the bar's success. `final` says whether every seed has
    reached its step budget, which `ship_row` needs.
    """
    from ..agents.checkpoint import load_checkpoint
    from ..envs.specs import validation_levels

    bad = [c for c in candidates or () if Path(c).name != c]
    if bad:
        raise SpecError(f"--candidates takes names of files in each seed's run, e.g. best.pt checkpoint.pt; not {', '.join(bad)}")
    statuses = check_row(run_dirs)
    env, agent = statuses[0].env, statuses[0].agent
    config = json.loads((statuses[0].run_dir / "config.json").read_text())
    need_success = BAR_BASELINE[(env, agent)][1]
    spec = make_spec(env)
    levels = validation_levels(validation_episodes)
    seeds = []
    for status in statuses:
        run = status.run_dir
        wanted = list(candidates) if candidates else seed_files(run)
        present = [c for c in wanted if (run / c).is_file()]
        if not present:
            raise SpecError(f"{run} has none of {', '.join(wanted)}: an archived run's files come back with "
                            f"vsearch campaign restore {run} --files {' '.join(wanted)}")
        scores = {}
        for name in present:
            scores[name] = {**validation_score(spec, run / name, levels),
                            "env_steps": int(load_checkpoint(run / name)["global_step"])}
            if on_scored:
                on_scored()
        chosen = max(scores, key=lambda n: bar_merit(scores[n], need_success))
        budget = budget_steps(config)
        seeds.append({
            "run": str(run), "seed": status.seed, "trained_steps": status.global_step, "budget": budget,
            "final": status.global_step >= budget,
            "file": chosen, "validation": scores[chosen], "candidates": scores,
            "meets_success": bool(bar_merit(scores[chosen], need_success)[0]),
        })
    eligible = [s for s in seeds if s["meets_success"]]
    shipping = max(eligible, key=lambda s: bar_merit(s["validation"], need_success)) if eligible else None
    return {
        "env": env, "agent": agent, "recipe": config.get("recipe"),
        "rule": (f"the shortest mean validation length among the seeds with success >= {need_success} "
                 f"(each seed by the best of {', '.join(candidates or ['best.pt', 'its latest weights'])}, "
                 "in the same order)"),
        "validation_levels": f"{levels[0]}..{levels[-1]}", "validation_episodes": len(levels),
        "final": all(s["final"] for s in seeds) and len(seeds) >= ROW_SEEDS,
        "seeds": seeds,
        "validation": {m: mean_std([s["validation"][m] for s in seeds]) for m in METRICS},
        "ships": None if shipping is None else {"run": shipping["run"], "seed": shipping["seed"], "file": shipping["file"]},
    }


def bar_verdicts(row: dict, files: Sequence[str], run_dirs: Sequence[str | Path], *, episodes: int, fresh_episodes: int,
                 runs: int, verdicts_dir: Path | None = None, progress: Callable[[int], None] | None = None,
                 test_plays: Sequence[Evaluation] | None = None) -> dict:
    """The row's seeds (`files`: each seed's weights, as its test figures played them) against the row's bar
    baseline on the test levels and the fresh block, paired: each block's report written where Table 4.1's
    bar section reads it. The test block pairs the seeds' test episodes (`test_plays`, one per file, as
    each seed's test figures played them; replayed exactly when not given) with the baseline's."""
    import shlex

    from ..compare import compare_agents, shown_path
    from ..experiments.verdicts import verdict_file

    env, agent = row["env"], row["agent"]
    bar = BAR_BASELINE[(env, agent)][0]
    spec = make_spec(env)
    command = shlex.join(["vsearch", "campaign", "seeds", *map(str, run_dirs), "--ship", "--runs", str(runs)])
    verdicts = {}
    for block, levels in (("test", test_levels(episodes)), ("fresh", fresh_levels(fresh_episodes))):
        played = [list(test_plays), [None]] if block == "test" and test_plays else None
        _, report = compare_agents(spec, [files, [bar]], levels, labels=(agent, bar), runs=runs, command=command,
                                   levels_label=f"the {len(levels)} {block} levels", progress=progress, played=played)
        path = verdict_file(env, agent, block, verdicts_dir)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(report, indent=1) + "\n")
        verdicts[block] = {"file": shown_path(str(path)), "bar": bar, "levels": report["levels"], "runs": runs,
                           **{m: {k: d[k] for k in ("a", "b", "difference", "ci95", "verdict")}
                              for m, d in report["metrics"].items()}}
    return verdicts


def ship_row(run_dirs: Sequence[str | Path], *, shipped_dir: Path = SHIPPED_DIR, episodes: int = NUM_TEST_LEVELS,
             runs: int = NUM_TEST_RUNS, table_json: Path | None = None, min_seeds: int = ROW_SEEDS,
             verdicts_dir: Path | None = None, fresh_episodes: int = NUM_FRESH_LEVELS,
             progress: Callable[[int], None] | None = None, **score_kwargs) -> dict:
    """Once a row's seeds are final: ship the seed the rule picks and measure the row once, on test and fresh levels.

    Every seed plays the test levels once. The shipped file's entry in metrics.json gains a
    `seeds` key: each seed's validation and test figures and their mean ± std over seeds (the
    thesis's ±). Then the row's seeds against its bar baseline, paired (`vsearch compare`, docs/RULES.md
    §4.5), on the test levels and on the fresh block: each report goes to
    `verdicts_dir/ENV_AGENT_BLOCK.json` (default: the one Table 4.1 and /results read), and its
    differences and verdicts into the row. `progress(n)` is told of every n sampled episodes that end.
    """
    from ..agents.policy import load_policy
    from ..evaluation import evaluate

    # refuse before any level is played
    statuses = check_row(run_dirs)
    budget = budget_steps(json.loads((statuses[0].run_dir / "config.json").read_text()))
    unfinished = [f"{s.run_dir} ({s.global_step:,} of {budget:,} steps)" for s in statuses if s.global_step < budget]
    if unfinished:
        raise SpecError("a row ships once its seeds are final; still training: " + ", ".join(unfinished))
    if len(statuses) < min_seeds:
        raise SpecError(f"a row ships over {min_seeds} seeds (the thesis's); {len(statuses)} given")
    row = score_row(run_dirs, **score_kwargs)
    if row["ships"] is None:
        return {"shipped": False, "reason": f"no seed reaches the bar's success on {row['validation_levels']}", **row}
    chosen = row["ships"]
    # the rule, not a comparison with the file shipped before (another recipe), decides: force.
    # The ship plays the chosen seed on the test levels; the loop below plays the others. Each play
    # is kept: the test block's verdict pairs those same episodes with the bar's.
    test_plays: dict[int, Evaluation] = {}
    entry = ship(chosen["run"], shipped_dir=shipped_dir, force=True, episodes=episodes, runs=runs,
                 table_json=None, candidates=[chosen["file"]], by="length",
                 validation_episodes=row["validation_episodes"],
                 scored={chosen["file"]: next(s["validation"] for s in row["seeds"] if s["seed"] == chosen["seed"])},
                 progress=progress, on_test_played=lambda play: test_plays.__setitem__(chosen["seed"], play))
    if not entry["shipped"]:  # the same levels and seed as the rule's scores: not expected, but never record over it
        return {**entry, "seeds": row}
    spec = make_spec(row["env"])
    # the weights each seed's test figures come from: the shipped seed's as shipped (the ship played its export)
    files = [str(shipped_dir / entry["file"]) if s["seed"] == chosen["seed"] else str(Path(s["run"]) / s["file"])
             for s in row["seeds"]]
    for s, file in zip(row["seeds"], files):
        if s["seed"] == chosen["seed"]:
            s["test"] = entry["test"]
            continue
        test_plays[s["seed"]] = evaluate(spec, load_policy(file, spec), episodes=episodes, runs=runs,
                                         on_episode_done=progress)
        summary = test_plays[s["seed"]].summary(level_uncertainty=True)
        s["test"] = {k: summary[k] for k in ("episodes", "runs", *METRICS)}
    row["test"] = {m: over_seeds([s["test"][m] for s in row["seeds"]], episodes) for m in METRICS}
    row["verdicts"] = bar_verdicts(row, files, run_dirs, episodes=episodes, fresh_episodes=fresh_episodes, runs=runs,
                                   verdicts_dir=verdicts_dir, progress=progress,
                                   test_plays=[test_plays[s["seed"]] for s in row["seeds"]])
    name = f"{row['env']}_{row['agent']}"
    if table_json is not None:
        from ..experiments.table import record_row
        from .campaign import _table_note

        names = ", ".join(f"s{s['seed']}" for s in row["seeds"])
        note = (f"mean ± std over {len(row['seeds'])} training seeds ({names}) of {row['recipe']}, each on the "
                f"test levels once; ships s{chosen['seed']}: " + _table_note(entry))
        record_row({"kind": "agent", **row["test"]}, row["env"], row["agent"], note, table_json)
    with _exclusive(shipped_dir):
        path = shipped_dir / "metrics.json"
        metrics = json.loads(path.read_text())
        metrics[name]["seeds"] = row
        path.write_text(json.dumps(metrics, indent=2) + "\n")
        write_readme_table(shipped_dir, metrics)
    return {**entry, "seeds": row}
