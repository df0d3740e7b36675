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
    FRESH_LEVEL_START,
    NUM_FRESH_LEVELS,
    NUM_TEST_LEVELS,
    NUM_TEST_RUNS,
    TEST_LEVEL_START,
    VALIDATION_LEVEL_START,
    SpecError,
    check_level,
    fresh_levels,
    make_spec,
    test_levels,
    validation_levels,
)
from .generated import running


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

    levels, label = protocol_levels(args)
    spec = make_spec(args.env, args.grid, reference_camera_heights=args.reference_camera_heights)
    pin_evaluation_threads()
    policy = make_policy(args.agent, spec, deterministic=args.deterministic, device=args.device)
    total = len(levels) * args.runs
    with tqdm(total=total, desc=f"{spec.name}/{args.agent}", unit="ep", file=sys.stderr, disable=args.quiet) as bar:
        result = evaluate(spec, policy, runs=args.runs, levels=levels, seed=args.seed, on_episode_done=bar.update)
    summary = result.summary()
    summary["agent"] = args.agent
    if args.levels is not None:
        summary["levels"] = label
    elif args.split == "validation":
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
          f"{label} × {args.runs} runs")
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


def _seed_files(agent: str) -> list[str]:
    """An agent named on the command line: one name or file, or several seeds' files joined by commas
    (a run directory stands for its best.pt)."""
    from pathlib import Path

    out = []
    for part in agent.split(","):
        path = Path(part)
        if path.is_dir():
            if not (path / "best.pt").is_file():
                raise CliError(f"{path} is a directory without best.pt; name a checkpoint file of that run")
            path = path / "best.pt"
            part = str(path)
        out.append(part)
    return out


def _print_differences(rows, first: str, second: str) -> None:
    print(f"{'metric':<9}{first[:14]:>15}{second[:14]:>15}{'difference':>12}{'95 % CI (paired)':>22}  verdict")
    for r in rows:
        digits = 1 if r.metric == "length" else 3
        print(f"{r.metric:<9}{r.a:>15.{digits}f}{r.b:>15.{digits}f}{r.difference:>+12.{digits}f}"
              f"{f'[{r.low:+.{digits}f}, {r.high:+.{digits}f}]':>22}  {r.verdict}")


def cmd_compare(args: argparse.Namespace) -> int:
    import shlex

    from tqdm import tqdm

    from .compare import compare_agents, reread_report

    if args.report:
        return _reread_comparison(args)
    if args.env is None or args.agents is None:
        raise CliError("--env and --agents are required (or --report FILE, to reread a written comparison)")
    levels, label = protocol_levels(args)
    spec = make_spec(args.env, args.grid, reference_camera_heights=args.reference_camera_heights)
    if args.resamples < 1000:
        raise CliError("--resamples must be at least 1000 for a 95 % interval")
    first, second = args.agents
    groups = [[str(p) for s in args.seeds for p in _seed_files(s)] if args.seeds else _seed_files(first), _seed_files(second)]
    pin_evaluation_threads()
    with tqdm(total=len(levels) * args.runs * sum(map(len, groups)), desc=f"{spec.name} compare", unit="ep",
              file=sys.stderr, disable=args.quiet) as bar:
        rows, report = compare_agents(
            spec, groups, levels, labels=(first, second), levels_label=label, runs=args.runs, seed=args.seed,
            resamples=args.resamples, deterministic=args.deterministic, device=args.device, progress=bar.update,
            command=shlex.join(["vsearch", "compare", "--env", spec.name, "--agents", first, second,
                                "--runs", str(args.runs), "--out", str(args.out)]))
    if args.out:
        from pathlib import Path

        Path(args.out).write_text(json.dumps(report, indent=1) + "\n")
    if args.json:
        print(json.dumps({k: v for k, v in report.items() if k not in ("per_level", "level_ids")}))
        return 0
    seeds = lambda g: f" ({len(g)} seeds)" if len(g) > 1 else ""  # noqa: E731
    print(f"env {spec.name} {spec.grid[0]}x{spec.grid[1]} · {label} × {args.runs} runs · "
          f"{first}{seeds(groups[0])} against {second}{seeds(groups[1])}")
    _print_differences(rows, first, second)
    print(f"length counts every episode, a failure at its steps; CI: {args.resamples:,} bootstrap resamples of "
          f"levels{' and seeds' if max(map(len, groups)) > 1 else ''}; docs/RULES.md §4.5")
    if args.by_seed:
        _print_seeds_alone(report, reread_report(report, by_seed=True)[1], first, second)
    return 0


def _reread_comparison(args: argparse.Namespace) -> int:
    """`vsearch compare --report FILE [--by-seed]`: a written comparison from its per-level values, nothing played."""
    from pathlib import Path

    from .compare import reread_report

    if args.env or args.agents or args.seeds or args.out:
        raise CliError("--report rereads a written comparison: leave out --env, --agents, --seeds and --out")
    path = Path(args.report)
    try:
        report = json.loads(path.read_text())
        whole, alone = reread_report(report, by_seed=args.by_seed)
    except OSError as err:
        raise CliError(f"cannot read {path}: {err.strerror}") from None
    except ValueError as err:  # json.JSONDecodeError is one
        raise CliError(f"{path}: {err}") from None
    written = report.get("metrics", {})
    matches = {r.metric: written.get(r.metric, {}).get("ci95") == [r.low, r.high] for r in whole}
    first, second = report.get("a", {}).get("agent", "a"), report.get("b", {}).get("agent", "b")
    if args.json:
        files = _seed_names(report, len(alone))
        print(json.dumps({"report": str(path), "levels": report.get("levels"), "a": first, "b": second,
                          "metrics": {r.metric: r.as_dict() for r in whole},
                          "reproduces_written_intervals": all(matches.values()),
                          "by_seed": [{"file": f, "metrics": {r.metric: r.as_dict() for r in rows}}
                                      for f, rows in zip(files, alone)]}))
        return 0
    seeds = len(report["per_level"]["a"])
    print(f"{path} · {report.get('levels', '?')} × {report.get('runs', '?')} runs · {first}"
          f"{f' ({seeds} seeds)' if seeds > 1 else ''} against {second} · recomputed, nothing replayed")
    _print_differences(whole, first, second)
    print("the file's intervals: " + ("reproduced exactly" if all(matches.values()) else
          "differ in " + ", ".join(m for m, ok in matches.items() if not ok) + " (written with another bootstrap?)"))
    _print_seeds_alone(report, alone, first, second)
    return 0


def _seed_names(report: dict, count: int) -> list[str]:
    return report.get("a", {}).get("seeds") or [f"seed {i + 1}" for i in range(count)]


def _print_seeds_alone(report: dict, alone, first: str, second: str) -> None:
    for f, rows in zip(_seed_names(report, len(alone)), alone):
        print(f"\n{f} alone against {second} (descriptive; the declared verdict is the whole comparison's)")
        _print_differences(rows, first, second)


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


def pin_evaluation_threads() -> None:
    """Trained policies play with one torch thread in every figure vsearch reports.

    A float sum split over more threads rounds differently, and a sampled action that sits
    on a probability boundary can flip, so the same file could score differently on a
    machine with another core count. The server's agent workers do the same (server/services/compute.py).
    """
    try:
        import torch
    except ImportError:  # baselines only: nothing to pin
        return
    torch.set_num_threads(1)


def parse_levels(text: str) -> tuple[list[int], str]:
    """--levels: test, validation, fresh (their whole declared blocks), START:COUNT, or a file of ids."""
    from pathlib import Path

    named = {"test": lambda: test_levels(), "validation": lambda: validation_levels(), "fresh": lambda: fresh_levels()}
    if text in named:
        levels = named[text]()
        return levels, f"the {len(levels)} {text} levels"
    if ":" in text and not Path(text).exists():
        start, _, count = text.partition(":")
        try:
            first, n = int(start.replace("_", "")), int(count.replace("_", ""))
        except ValueError:
            raise CliError(f"--levels START:COUNT needs two integers, got {text!r}") from None
        if first < 0 or not 1 <= n <= 1_000_000:
            raise CliError(f"--levels START:COUNT needs START >= 0 and 1 <= COUNT <= 1,000,000, got {text!r}")
        return list(range(first, first + n)), f"{n} levels from {first:,}"
    path = Path(text)
    if not path.is_file():
        raise CliError(f"--levels takes test, validation, fresh ({NUM_FRESH_LEVELS} levels from {FRESH_LEVEL_START:,}), "
                       f"START:COUNT or a file of level ids; {text!r} is none of them")
    words = [w for line in path.read_text().splitlines() for w in line.split("#", 1)[0].replace(",", " ").split()]
    try:
        levels = [int(w) for w in words]
    except ValueError as err:
        raise CliError(f"{path} must hold integer level ids, one per line or separated by spaces ({err})") from None
    if not levels:
        raise CliError(f"{path} holds no level ids")
    try:
        levels = [check_level(v) for v in levels]
    except SpecError as err:
        raise CliError(f"{path}: {err}") from None
    return levels, f"{len(levels)} levels from {path.name}"


def protocol_levels(args: argparse.Namespace) -> tuple[list[int], str]:
    """The levels `add_protocol_args` chose, and how a table names them: --levels, else the
    first --episodes of --split (the validation range picks checkpoints; the test range is only
    for the final table)."""
    if args.episodes < 1 or args.runs < 1:
        raise CliError("--episodes and --runs must be at least 1")
    if getattr(args, "levels", None) is not None:
        return parse_levels(args.levels)
    if args.split == "validation":
        return validation_levels(args.episodes), f"{args.episodes} validation levels"
    return test_levels(args.episodes), f"{args.episodes} test levels"


def add_protocol_args(p: argparse.ArgumentParser) -> None:
    """The Table-4.1 protocol's knobs (docs/RULES.md §4), the same for every command that plays agents."""
    p.add_argument("--episodes", type=int, default=NUM_TEST_LEVELS, help="number of levels (the first N of the chosen split)")
    p.add_argument("--split", choices=("test", "validation"), default="test",
                   help="test: the held-out levels of Table 4.1; validation: the range that picks checkpoints "
                        f"(up to {TEST_LEVEL_START - VALIDATION_LEVEL_START:,} levels, never trained on)")
    p.add_argument("--levels", default=None, metavar="WHICH",
                   help=f"any levels instead of --split/--episodes: test, validation, fresh (the declared block of "
                        f"{NUM_FRESH_LEVELS} from {FRESH_LEVEL_START:,}), START:COUNT, or a file of level ids")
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
# The one default database (the server's settings and its migrations read it from here too).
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

    c = sub.add_parser("compare", help="paired per-level difference of two agents on the same levels, with a 95 %% CI and a verdict")
    add_env_args(c, required=False)
    c.add_argument("--agents", nargs=2, default=None, metavar=("A", "B"),
                   help="the agent and the one it is judged against (its bar): a baseline, temporal, spatial, a checkpoint "
                        ".pt or a run directory; several seeds of one agent joined by commas")
    c.add_argument("--seeds", nargs="+", default=None, metavar="DIR",
                   help="training seeds of A (run directories or checkpoints); A is then only its label")
    add_protocol_args(c)
    c.add_argument("--resamples", type=int, default=10_000, help="bootstrap resamples")
    c.add_argument("--out", default=None, help="also write the whole comparison, per-level values included, to this JSON file")
    c.add_argument("--report", default=None, metavar="FILE",
                   help="instead of playing: reread a comparison written by --out or a ship (its verdict file), "
                        "recompute its intervals from the per-level values and check them against the file's")
    c.add_argument("--by-seed", action="store_true",
                   help="also each of A's training seeds alone against B, from the same per-level values (descriptive)")
    add_json_option(c)
    add_quiet_option(c)
    add_reference_heights_arg(c)
    c.set_defaults(func=cmd_compare)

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
        with running(sys.argv[1:] if argv is None else argv):  # the files it writes name this command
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
