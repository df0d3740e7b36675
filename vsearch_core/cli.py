"""The `vsearch` command. Core subcommands live here; other packages add theirs via entry points.

Entry points in the group `vsearch.commands` name a `register(subparsers)` function, so
the core never imports the server or the UI.
"""

from __future__ import annotations

import argparse
import json
import sys
from importlib.metadata import entry_points

from .envs.specs import (
    ENV_NAMES,
    NUM_TEST_LEVELS,
    NUM_TEST_RUNS,
    TEST_LEVEL_START,
    VALIDATION_LEVEL_START,
    SpecError,
    make_spec,
    validation_levels,
)


class CliError(Exception):
    """A user mistake: printed as one line, exit status 2, no traceback."""


def _fmt(stat: dict, digits: int) -> str:
    if stat["mean"] is None:
        return "n/a"
    return f"{stat['mean']:.{digits}f} ± {stat['std']:.{digits}f}"


def cmd_evaluate(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from .evaluation import LENGTH_PERCENTILES, evaluate
    from .policies import make_policy

    levels = protocol_levels(args)
    spec = make_spec(args.env, args.grid, reference_camera_heights=args.reference_camera_heights)
    policy = make_policy(args.agent, spec, deterministic=args.deterministic, device=args.device)
    total = args.episodes * args.runs
    with tqdm(total=total, desc=f"{spec.name}/{args.agent}", unit="ep", file=sys.stderr, disable=args.quiet) as bar:
        result = evaluate(spec, policy, episodes=args.episodes, runs=args.runs, levels=levels, seed=args.seed,
                          on_episode_done=bar.update)
    summary = result.summary()
    summary["agent"] = args.agent
    if levels is not None:
        summary["split"] = "validation"
    if spec.reference_camera_heights:
        summary["reference_camera_heights"] = True
    if args.lengths:
        summary["length_distribution"] = result.length_distribution()
    if args.behaviour:
        summary["behaviour"] = result.behaviour()
    if args.json:
        print(json.dumps(summary))
        return 0
    variant = " · reference cube heights" if spec.reference_camera_heights else ""
    print(f"env {spec.name} {spec.grid[0]}x{spec.grid[1]}{variant} · agent {args.agent} · "
          f"{args.episodes} {args.split} levels × {args.runs} runs")
    print(f"{'metric':<10}{'mean ± std over runs':>26}")
    print(f"{'SPL':<10}{_fmt(summary['spl'], 3):>26}")
    print(f"{'success':<10}{_fmt(summary['success'], 3):>26}")
    print(f"{'length':<10}{_fmt(summary['length'], 2):>26}")
    if args.lengths:
        dist = summary["length_distribution"]
        if dist["n"] == 0:
            print("no successful episode: no length distribution")
        else:
            cells = " ".join(f"p{q} {dist[f'p{q}']:.0f}" for q in LENGTH_PERCENTILES)
            print(f"lengths of {dist['n']} successful episodes: {cells} · max {dist['max']:.0f} · "
                  f"{dist['share_over_2x_median']:.1%} over twice the median")
    if args.behaviour:
        print_behaviour(summary["behaviour"])
    return 0


BEHAVIOUR_ROWS = (  # (key, label, format) of `search_behaviour`'s figures, in the order printed
    ("mean_steps", "steps per episode", "{:.1f}"),
    ("revisit_share", "moves into a visited cell", "{:.1%}"),
    ("blocked_share", "moves off the grid", "{:.1%}"),
    ("cells_visited", "cells visited per episode", "{:.1f}"),
    ("coverage", "share of the grid visited", "{:.1%}"),
    ("passed_over_share", "target cells left unfound", "{:.1%}"),
    ("episodes_passing_over", "episodes leaving a target", "{:.1%}"),
    ("wasted_press_share", "INDICATEs that found nothing", "{:.1%}"),
)


def print_behaviour(groups: dict[str, dict]) -> None:
    """The `--behaviour` table: one column per group of episodes."""
    names = {"all": "all episodes", "over_2x_median": "over 2x median"}
    heads = [f"{names.get(g, g)} ({b['episodes']})" for g, b in groups.items()]
    print(f"{'search behaviour':<30}" + "".join(f"{h:>22}" for h in heads))
    for key, label, form in BEHAVIOUR_ROWS:
        cells = [form.format(b[key]) if b.get(key) is not None else "n/a" for b in groups.values()]
        print(f"{label:<30}" + "".join(f"{c:>22}" for c in cells))


def protocol_levels(args: argparse.Namespace) -> list[int] | None:
    """The levels `add_protocol_args` chose: the validation range's first N, or None for the test levels."""
    if args.episodes < 1 or args.runs < 1:
        raise CliError("--episodes and --runs must be at least 1")
    # the validation range picks checkpoints; the test range is only for the final table
    return validation_levels(args.episodes) if args.split == "validation" else None


def add_protocol_args(p: argparse.ArgumentParser) -> None:
    """The Table-4.1 protocol's knobs (docs/RULES.md §4), the same for every command that plays agents."""
    p.add_argument("--episodes", type=int, default=NUM_TEST_LEVELS, help="number of levels (the first N of the chosen split)")
    p.add_argument("--split", choices=("test", "validation"), default="test",
                   help="test: the held-out levels of Table 4.1; validation: the range that picks checkpoints "
                        f"(up to {TEST_LEVEL_START - VALIDATION_LEVEL_START:,} levels, never trained on)")
    p.add_argument("--runs", type=int, default=NUM_TEST_RUNS, help="runs that differ only in the policy's random seed")
    p.add_argument("--seed", type=int, default=0, help="seed of the first run; run r uses seed+r")
    p.add_argument("--deterministic", action="store_true", help="trained agents take the most likely action instead of sampling")
    p.add_argument("--device", default="cpu", help="torch device for trained agents")


def _grid(value: str) -> int | tuple[int, int]:
    try:
        if "x" in value:
            h, w = value.lower().split("x")
            return int(h), int(w)
        return int(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"grid must be N or HxW, got {value!r}") from None


def add_env_args(p: argparse.ArgumentParser, *, required: bool = True) -> None:
    p.add_argument("--env", required=required, choices=ENV_NAMES, help="which search environment")
    p.add_argument("--grid", type=_grid, default=None, help="grid size N (N×N) or HxW; gaussian/terrain only")


# The options several commands share, each defined once so that it reads the same everywhere.
DEFAULT_DB_URL = "sqlite:///./vsearch.db"


def add_db_option(p: argparse.ArgumentParser, what: str = "the server's database") -> None:
    p.add_argument("--db", default=None,
                   help=f"{what}: a SQLAlchemy URL (default $VSEARCH_DATABASE_URL, else {DEFAULT_DB_URL})")


def add_json_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--json", action="store_true", help="print exactly one JSON object on stdout")


def add_quiet_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def add_reference_heights_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--reference-camera-heights", action="store_true",
        help="camera scenes with the reference code's transposed cube-height lookup, to compare against "
        "(docs/RULES.md §5.3); default: vsearch's fixed lookup",
    )


class DefaultsHelpFormatter(argparse.HelpFormatter):
    """Each option's help ends with its default, unless the help already says it, the option is a flag,
    or there is none."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        default = action.default
        if (not action.option_strings or action.nargs == 0 or default is None or default == argparse.SUPPRESS
                or default == [] or "%(default)" in text or "default" in text.lower()):
            return text
        return text + " (default: %(default)s)"


class Parser(argparse.ArgumentParser):
    """argparse with defaults in --help; subcommands' parsers are of this class too (argparse
    makes them with the parent's class)."""

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("formatter_class", DefaultsHelpFormatter)
        super().__init__(*args, **kwargs)


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(prog="vsearch", description="Visual search with RL agents and with people.")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("evaluate", help="score an agent on the fixed held-out test levels (Table 4.1 protocol)")
    add_env_args(p)
    p.add_argument("--agent", required=True, help="baseline (random, greedy, exhaustive, handcrafted), temporal, spatial, or a checkpoint .pt")
    add_protocol_args(p)
    p.add_argument("--lengths", action="store_true",
                   help="also report percentiles of the successful episodes' lengths (is the mean a tail?)")
    p.add_argument("--behaviour", action="store_true",
                   help="also report where the steps went: revisits, moves off the grid, cells visited, "
                        "targets left unfound, wasted INDICATEs; over all episodes and over the tail")
    add_json_option(p)
    add_quiet_option(p)
    add_reference_heights_arg(p)
    p.set_defaults(func=cmd_evaluate)

    for ep in entry_points(group="vsearch.commands"):
        try:
            ep.load()(sub)
        except ImportError as err:  # an optional part that is not installed should not break the rest
            print(f"vsearch: skipping '{ep.name}' commands ({err})", file=sys.stderr)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (CliError, SpecError) as err:
        print(f"vsearch {args.command}: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    # run the package's copy of this module, so that `CliError` raised by plugin
    # commands (which import `vsearch_core.cli`) is the class `main` catches
    from vsearch_core.cli import main as package_main

    sys.exit(package_main())
