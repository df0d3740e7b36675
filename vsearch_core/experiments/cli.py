"""`vsearch reproduce table|rejudge|figures|probe` and `vsearch experiment scaling|generalization|plot`."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..agents.kinds import AGENT_KINDS
from ..cli import CliError, add_quiet_option, add_reference_heights_arg
from ..envs.specs import ENV_NAMES, NUM_TEST_LEVELS, NUM_TEST_RUNS
from .sweeps import HELDOUT_EVERY


def cmd_table(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from .table import reproduce_table, to_markdown, total_episodes

    if args.levels < 1 or args.runs < 1:
        raise CliError("--levels and --runs must be at least 1")
    if args.reference_camera_heights and "camera" not in args.envs:
        raise CliError("--reference-camera-heights changes camera scenes only; add camera to --envs")
    total = total_episodes(args.envs, args.agents, args.levels, args.runs)
    with tqdm(total=total, desc="Table 4.1", unit="ep", file=sys.stderr, disable=args.quiet) as bar:
        rows = reproduce_table(
            Path(args.out), levels=args.levels, runs=args.runs, envs=args.envs, agents=args.agents,
            db_url=args.db, reference_camera_heights=args.reference_camera_heights, progress=bar.update, log=bar.write,
        )
    print(to_markdown(rows, args.levels, args.runs))
    print(f"wrote {Path(args.out) / 'table-4-1.md'} and table-4-1.json", file=sys.stderr)
    return 0


def cmd_rejudge(args: argparse.Namespace) -> int:
    from ..thesis import SHIPPED_TABLE
    from .table import rejudge

    path = Path(args.table) if args.table else SHIPPED_TABLE
    try:
        rows = rejudge(path)
    except (OSError, ValueError, KeyError) as err:
        raise CliError(f"{path} is not a table that vsearch reproduce table wrote ({err})") from None
    print(f"judged {len(rows)} rows again; wrote {path} and {path.with_suffix('.md')}", file=sys.stderr)
    return 0


def cmd_figures(args: argparse.Namespace) -> int:
    from .figures import reproduce_figures

    run_dirs = [Path(p) for p in args.run_dirs]
    missing = [str(p) for p in run_dirs if not (p / "progress.csv").is_file()]
    if missing:
        raise CliError(f"not training run directories (no progress.csv): {', '.join(missing)}")
    for path in reproduce_figures(Path(args.out), run_dirs):
        print(path)
    return 0


def cmd_probe(args: argparse.Namespace) -> int:
    from .probe import probe_table, to_markdown

    if args.train_episodes < 1 or args.test_episodes < 1:
        raise CliError("--train-episodes and --test-episodes must be at least 1")
    log = (lambda m: None) if args.quiet else (lambda m: print(m, file=sys.stderr, flush=True))
    rows = probe_table(args.envs, train_episodes=args.train_episodes, test_episodes=args.test_episodes,
                       seed=args.seed, log=log)
    print(to_markdown(rows))
    return 0


def _sweep(args: argparse.Namespace, trials: list[dict]) -> int:
    from .sweeps import run_sweep

    if args.parallel is not None and args.parallel < 1:
        raise CliError("--parallel must be at least 1")
    print(f"{len(trials)} trials → {args.out} (Ray {'at ' + args.address if args.address else 'local'})", file=sys.stderr)

    def progress(result):
        final = result.get("final", {})
        print(f"  {result['trial']}: {result['status']} · step {final.get('global_step')} · "
              f"length {final.get('episode_length')} · success {final.get('success')}", file=sys.stderr)

    run_sweep(trials, Path(args.out), address=args.address, parallel=args.parallel, progress=progress)
    return 0


def _recipes(values: list[str]) -> dict[str, dict]:
    """--recipe AGENT=FILE, each agent once: {agent: the recipe's PPO settings and its path}."""
    from ..research.cli import load_recipe

    recipes: dict[str, dict] = {}
    for value in values:
        agent, sep, file = value.partition("=")
        if not sep or agent not in AGENT_KINDS or not file:
            raise CliError(f"--recipe takes AGENT=FILE with AGENT one of {', '.join(AGENT_KINDS)}, not {value!r}")
        if agent in recipes:
            raise CliError(f"--recipe gives {agent} twice")
        recipe = load_recipe(Path(file))
        if recipe.get("agent", agent) != agent:
            raise CliError(f"the recipe {file} trains the {recipe['agent']} agent, not {agent}")
        recipes[agent] = {**recipe, "recipe": file}
    return recipes


def _trial_settings(args: argparse.Namespace) -> dict:
    """What every trial of the sweep shares: the recipes, the held-out cadence and any PPO override."""
    if args.steps < 1 or args.seeds < 1:
        raise CliError("--steps and --seeds must be at least 1")
    if args.heldout_every < 1 or args.heldout_episodes < 1:
        raise CliError("--heldout-every and --heldout-episodes must be at least 1")
    over = {"recipes": _recipes(args.recipe), "validate_every": args.heldout_every,
            "validation_episodes": args.heldout_episodes}
    for name in ("num_envs", "num_steps", "num_minibatches", "checkpoint_every"):
        if getattr(args, name):
            over[name] = getattr(args, name)
    return over


def cmd_scaling(args: argparse.Namespace) -> int:
    from .sweeps import scaling_trials

    return _sweep(args, scaling_trials(args.seeds, args.steps, grids=tuple(args.grids), agents=tuple(args.agents),
                                       **_trial_settings(args)))


def cmd_generalization(args: argparse.Namespace) -> int:
    from .sweeps import generalization_trials

    sizes = tuple(None if s in ("all", "unlimited") else int(s) for s in args.sizes)
    return _sweep(args, generalization_trials(args.seeds, args.steps, sizes=sizes, agents=tuple(args.agents),
                                              **_trial_settings(args)))


def cmd_plot(args: argparse.Namespace) -> int:
    from .sweep_figures import plot_sweeps

    if args.smooth_steps < 0:
        raise CliError("--smooth-steps must be 0 (no smoothing) or more")
    for path in plot_sweeps([Path(d) for d in args.sweeps], Path(args.out), smooth_steps=args.smooth_steps):
        print(path)
    return 0


def register(sub) -> None:
    rep = sub.add_parser("reproduce", help="reproduce the thesis's Table 4.1 and appendix figures")
    rsub = rep.add_subparsers(dest="what", required=True, metavar="WHAT")
    p = rsub.add_parser("table", help="every baseline and agent on every env, beside Table 4.1")
    p.add_argument("--runs", type=int, default=NUM_TEST_RUNS, help="runs per row (policy seeds)")
    p.add_argument("--levels", "--episodes", dest="levels", type=int, default=NUM_TEST_LEVELS,
                   help="test levels per run: 100 as in the thesis; 300 or more for fidelity checks (standard errors shrink as 1/sqrt(N))")
    p.add_argument("--envs", nargs="+", default=list(ENV_NAMES), choices=ENV_NAMES, help="which envs")
    p.add_argument("--agents", nargs="+", default=None, help="rows to run (default: all baselines + temporal + spatial)")
    p.add_argument("--db", default=None, help="study database URL: adds the human rows")
    p.add_argument("--out", default="reproduce", help="output dir; finished evaluations in it are reused")
    add_quiet_option(p)
    add_reference_heights_arg(p)
    p.set_defaults(func=cmd_table)
    p = rsub.add_parser("rejudge", help="judge a saved table again from its measured cells (no episode is played); "
                        "the shipped table also gets the bar verdicts in experiments/results/verdicts/")
    p.add_argument("table", nargs="?", default=None, help="a table-4-1.json (default: the shipped one)")
    p.set_defaults(func=cmd_rejudge)
    p = rsub.add_parser("figures", help="Appendix B search paths, Appendix C memory, learning curves")
    p.add_argument("--out", default="figures", help="output dir for the PNGs")
    p.add_argument("--run-dirs", nargs="*", default=[], metavar="DIR", help="training run dirs for the learning curves")
    p.set_defaults(func=cmd_figures)
    p = rsub.add_parser("probe", help="Appendix C's number: a linear probe on the spatial memory's first PCA "
                        "components, visited vs unvisited cells, shipped and untrained spatial policies")
    p.add_argument("--envs", nargs="+", default=list(ENV_NAMES), choices=ENV_NAMES, help="which envs")
    p.add_argument("--train-episodes", type=int, default=20, help="validation-range episodes the PCA and probe are fit on")
    p.add_argument("--test-episodes", type=int, default=20, help="held-out validation-range episodes it is scored on")
    p.add_argument("--seed", type=int, default=0, help="policy seed (and the untrained network's init seed)")
    add_quiet_option(p)
    p.set_defaults(func=cmd_probe)

    exp = sub.add_parser("experiment", help="the thesis's sweeps (Figs 4.1, 4.2) as Ray tasks")
    esub = exp.add_subparsers(dest="what", required=True, metavar="WHAT")
    for name, func, default_out in (("scaling", cmd_scaling, "sweeps/scaling"), ("generalization", cmd_generalization, "sweeps/generalization")):
        p = esub.add_parser(name, help="Fig. 4.1: gaussian 10/15/20" if name == "scaling" else "Fig. 4.2: terrain with 500..10000 and unlimited training levels")
        p.add_argument("--seeds", type=int, default=3, help="seeds per configuration")
        p.add_argument("--steps", type=int, default=25_000_000, help="env steps per trial (scale down for a quick look)")
        p.add_argument("--agents", nargs="+", default=list(AGENT_KINDS), choices=AGENT_KINDS)
        if name == "scaling":
            p.add_argument("--grids", nargs="+", type=int, default=[10, 15, 20], help="gaussian grid sides")
        else:
            p.add_argument("--sizes", nargs="+", default=["500", "1000", "5000", "10000", "all"], help="training-set sizes ('all' = unlimited)")
        p.add_argument("--address", default=None, help="Ray cluster address (default: local Ray on this machine)")
        p.add_argument("--parallel", type=int, default=None,
                       help="trials at once on local Ray (default: one per core); e.g. 1 beside a campaign run")
        p.add_argument("--out", default=default_out, help="sweep dir; finished trials are skipped, interrupted ones resume")
        p.add_argument("--recipe", action="append", default=[], metavar="AGENT=FILE",
                       help="train AGENT's trials from a recipe (campaign/recipes/*.toml: its PPO settings, with this "
                            "sweep's env, grid or training-set size, seed and --steps); repeat per agent. "
                            "Default: vsearch train's defaults (Table 3.1)")
        p.add_argument("--heldout-every", type=int, default=HELDOUT_EVERY,
                       help="env steps between held-out scores (validation.csv)")
        p.add_argument("--heldout-episodes", type=int, default=100,
                       help="held-out validation levels scored each time (never the test levels)")
        p.add_argument("--num-envs", type=int, default=None, help="override PPO envs per trial")
        p.add_argument("--num-steps", type=int, default=None, help="override PPO steps per rollout")
        p.add_argument("--num-minibatches", type=int, default=None, help="override PPO minibatches")
        p.add_argument("--checkpoint-every", type=int, default=None, help="override iterations between checkpoints")
        p.set_defaults(func=func)
    p = esub.add_parser("plot", help="Figs 4.1 and 4.2 from the sweeps' trial folders, their budget written on them")
    p.add_argument("sweeps", nargs="+", metavar="SWEEP_DIR", help="the --out folders of scaling and/or generalization")
    p.add_argument("--out", default="figures", help="folder for figure-4-1.png/.json and figure-4-2.png/.json")
    p.add_argument("--smooth-steps", type=int, default=HELDOUT_EVERY,
                   help="training curves: trailing mean over this many env steps (0: none)")
    p.set_defaults(func=cmd_plot)
