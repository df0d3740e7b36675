"""`vsearch train` and `vsearch plot curves`, registered through the `vsearch.commands` entry point."""

from __future__ import annotations

import argparse
import ast
import inspect
import json
import math
import sys
import time
import typing
from dataclasses import MISSING, asdict, fields
from pathlib import Path

from ..agents.config import PPOConfig
from ..agents.kinds import AGENT_KINDS
from ..cli import (
    CliError,
    _fmt,
    add_env_args,
    add_json_option,
    add_protocol_args,
    add_quiet_option,
    pin_evaluation_threads,
    protocol_levels,
)
from ..envs.specs import NUM_FRESH_LEVELS, NUM_TEST_LEVELS, NUM_TEST_RUNS

# flags that read better than the field name; everything else is --field-name
_ALIASES = {"total_timesteps": "--steps"}
_SKIP = {"env", "grid", "agent", "recipe"}  # given by add_env_args / --agent / --recipe
ARCHIVED_FILES_CHOICES = ("checkpoint.pt", "init.pt", "best.pt", "agent.pt")  # campaign.ARCHIVED_FILES, without importing numpy
# what may change between parts of one run: the budget, the machine and the bookkeeping
_RESUMABLE = ("total_timesteps", "device", "threads", "checkpoint_every", "checkpoint_minutes", "validate_every")


def field_docs(cls: type) -> dict[str, str]:
    """The one-line docstring under each dataclass field, used as its --help."""
    docs, tree = {}, ast.parse(inspect.getsource(cls))
    body = tree.body[0].body
    for node, after in zip(body, body[1:]):
        if isinstance(node, ast.AnnAssign) and isinstance(after, ast.Expr) and isinstance(after.value, ast.Constant):
            docs[node.target.id] = str(after.value.value).strip()
    return docs


def _optional_int(value: str) -> int | None:
    return None if value.lower() in ("none", "all", "inf") else int(value)


def _optional_float(value: str) -> float | None:
    return None if value.lower() == "none" else float(value)


def _bool(value: str) -> bool:
    if value.lower() in ("1", "true", "yes", "on"):
        return True
    if value.lower() in ("0", "false", "no", "off"):
        return False
    raise argparse.ArgumentTypeError(f"expected true or false, got {value!r}")


def _add_config_args(p: argparse.ArgumentParser) -> None:
    docs = field_docs(PPOConfig)
    hints = typing.get_type_hints(PPOConfig)
    for f in fields(PPOConfig):
        if f.name in _SKIP:
            continue
        hint = hints[f.name]
        parse = {int: int, float: float, bool: _bool, str: str, int | None: _optional_int, float | None: _optional_float, str | None: str}[hint]
        flag = _ALIASES.get(f.name, "--" + f.name.replace("_", "-"))
        default = f.default if f.default is not MISSING else None
        p.add_argument(flag, dest=f.name, type=parse, default=None, help=f"{docs.get(f.name, '')} (default {default})")


def load_recipe(path: Path) -> dict[str, typing.Any]:
    """A recipe's PPO settings: its [config] table, every key a PPOConfig field.

    A recipe fixes one Table 4.1 row's training (campaign/recipes/*.toml), so that its seeds
    differ only in --seed; its [departures] table says why each setting leaves Table 3.1.
    """
    import tomllib

    try:
        recipe = tomllib.loads(path.read_text())
    except OSError as err:
        raise CliError(f"cannot read the recipe {path}: {err.strerror}") from None
    except tomllib.TOMLDecodeError as err:
        raise CliError(f"the recipe {path} is not valid TOML: {err}") from None
    values = recipe.get("config")
    if not isinstance(values, dict):
        raise CliError(f"the recipe {path} has no [config] table of PPO settings")
    known = {f.name for f in fields(PPOConfig)} - {"recipe"}
    unknown = sorted(set(values) - known)
    if unknown:
        raise CliError(f"the recipe {path} sets {', '.join(unknown)}, which are not PPO settings (see vsearch train --help)")
    undefended = sorted(set(recipe.get("departures", {})) - set(values))
    if undefended:
        raise CliError(f"the recipe {path} explains departures it does not make: {', '.join(undefended)}")
    return values


def cmd_train(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from ..agents.policy import make_trained_policy
    from ..agents.ppo import train
    from ..envs.specs import make_spec
    from ..evaluation import evaluate

    given = {f.name: getattr(args, f.name) for f in fields(PPOConfig) if f.name not in _SKIP and getattr(args, f.name) is not None}
    if args.recipe and not args.resume:
        recipe = load_recipe(Path(args.recipe))
        for key, flag in (("env", args.env), ("agent", args.agent)):
            if key in recipe and recipe[key] != flag:
                raise CliError(f"the recipe {args.recipe} trains {key} {recipe[key]!r}, not {flag!r}")
        given = {**{k: v for k, v in recipe.items() if k not in _SKIP}, **given, "recipe": str(args.recipe)}
    grid = args.grid
    if isinstance(grid, tuple):  # --grid HxW, as everywhere; a square one is stored as N
        grid = grid[0] if grid[0] == grid[1] else grid
    spec = make_spec(args.env, grid)
    out = Path(args.out) if args.out else Path("runs") / f"{spec.name}_{args.agent}_s{given.get('seed', 1)}_{time.strftime('%Y%m%d-%H%M%S')}"

    if args.resume:
        if not (out / "config.json").is_file():
            raise CliError(f"--resume needs --out pointing at a run directory with config.json ({out} has none)")
        saved = json.loads((out / "config.json").read_text())
        saved_grid = PPOConfig.from_dict({"grid": saved.get("grid")}).grid
        if saved["env"] != spec.name or saved["agent"] != args.agent or saved_grid != grid:
            raise CliError(f"{out} trained {saved['agent']} on {saved['env']} (grid {saved.get('grid')}); resume it with the same --env/--agent/--grid")
        # only the budget and the machine may change between parts of one run
        overrides = {k: v for k, v in given.items() if k in _RESUMABLE}
        config = PPOConfig.from_dict({**saved, **overrides})
    else:
        # a fresh start rewrites config.json and progress.csv: never over a run that is already there
        held = [name for name in ("config.json", "progress.csv", "checkpoint.pt") if (out / name).is_file()]
        if held:
            raise CliError(f"{out} already holds a training run ({', '.join(held)}); continue it with --resume "
                           f"(from its checkpoint.pt), or give a new --out. Nothing was changed")
        config = PPOConfig(env=spec.name, grid=grid, agent=args.agent, **given)
    config.check()

    resumed_step = 0
    if args.resume:
        from ..agents.checkpoint import load_checkpoint

        resumed_step = int(load_checkpoint(out / "checkpoint.pt")["global_step"])
    started = time.time()
    # initial= makes the rate and the ETA count only this piece's steps, not the resumed ones
    bar = tqdm(total=config.num_iterations * config.batch_size, initial=resumed_step, unit="step", unit_scale=True,
               desc=f"{spec.name}/{args.agent}", file=sys.stderr, disable=args.quiet, dynamic_ncols=True)

    def show(stats: dict) -> None:
        bar.n = stats["global_step"]
        bar.set_postfix(sps=f"{stats['sps']:.0f}", length=f"{stats['episode_length']:.1f}", success=f"{stats['success']:.2f}", refresh=False)
        bar.refresh()

    agent, _, interrupted = train(config, out, resume=args.resume, on_iteration=show)
    bar.close()
    train_seconds = time.time() - started
    if interrupted:
        step = bar.n
        print(f"stopped at step {step:,}; checkpoint saved. Continue with: vsearch train --env {spec.name} --agent {args.agent}"
              f" --out {out} --resume", file=sys.stderr)
        print(json.dumps({"run_dir": str(out), "global_step": step, "interrupted": True}))
        return 130

    summary: dict = {"run_dir": str(out), "global_step": config.num_iterations * config.batch_size, "train_seconds": round(train_seconds, 1)}
    if args.test_episodes > 0:  # only when asked: test levels are measured once, when a result is final
        policy = make_trained_policy(agent.cpu(), out.name, deterministic=False)
        result = evaluate(spec, policy, episodes=args.test_episodes, runs=args.test_runs)
        summary["test"] = result.summary()
        (out / "eval.json").write_text(json.dumps(summary["test"], indent=2))
    print(json.dumps(summary))
    return 0


def cmd_plot_curves(args: argparse.Namespace) -> int:
    from ..experiments.curves import plot_curves

    path = plot_curves([Path(d) for d in args.run_dirs], Path(args.out), metric=args.metric, points=args.points, smooth=args.smooth)
    print(path)
    return 0


def cmd_plot_lengths(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from ..engine import ScenePool
    from ..envs.specs import make_spec
    from ..evaluation import evaluate
    from ..experiments.lengths import compare_lengths, plot_lengths
    from ..extras import pyplot
    from ..policies import make_policy

    levels, label = protocol_levels(args)
    if Path(args.out).suffix.lower() not in (".png", ".svg", ".pdf"):
        raise CliError(f"--out must end in .png, .svg or .pdf, got {args.out!r}")
    pyplot()  # a missing matplotlib says so now, not after the evaluations
    spec = make_spec(args.env, args.grid)
    pin_evaluation_threads()
    policies = [make_policy(a, spec, deterministic=args.deterministic, device=args.device) for a in args.agents]
    pool = ScenePool(spec, len(levels) + 1)  # each scene built once for all agents
    results = []
    for agent, policy in zip(args.agents, policies):
        with tqdm(total=len(levels) * args.runs, desc=f"{spec.name}/{agent}", unit="ep", file=sys.stderr,
                  disable=args.quiet) as bar:
            result = evaluate(spec, policy, runs=args.runs, levels=levels, seed=args.seed,
                              on_episode_done=bar.update, pool=pool)
        result.agent = agent
        results.append(result)
    rows = compare_lengths(results)
    title = (f"{spec.name} {spec.grid[0]}x{spec.grid[1]} · {label} × {args.runs} "
             f"run{'s' if args.runs > 1 else ''}"
             f"{' · argmax' if args.deterministic else ''}")
    path = plot_lengths(results, Path(args.out), title=title)
    if args.json:
        print(json.dumps({"figure": str(path), "rows": [asdict(r) for r in rows]}))
        return 0
    fmt = lambda v, spec_: "-" if v is None else format(v, spec_)  # noqa: E731
    print(title)
    print(f"{'agent':<34}{'success':>8}{'mean':>8}{'median':>8}{'p90':>7}{'>2x med':>9}  vs {args.agents[0]}")
    for r in rows:
        versus = "" if r is rows[0] else f"shorter on {fmt(r.shorter_share, '.0%')}, longer on {fmt(r.longer_share, '.0%')}"
        print(f"{r.agent:<34}{r.success:>8.3f}{fmt(r.mean, '.1f'):>8}{fmt(r.median, '.1f'):>8}{fmt(r.p90, '.0f'):>7}"
              f"{fmt(r.share_over_2x_median, '.1%'):>9}  {versus}")
    print(path)
    return 0


def campaign_run_dirs(paths: list[str]) -> list[str]:
    """The run folders among `paths`: a shell glob like `campaign/*` also matches the folder's
    README and its recipes/ (no config.json), which are passed over; a list without a run
    folder still fails with what to do."""
    dirs = [p for p in paths if Path(p).is_dir() and ((Path(p) / "config.json").is_file() or len(paths) == 1)]
    if not dirs:
        raise CliError(f"no run directory among {' '.join(paths)}: pass campaign/NAME folders (or campaign/*)")
    return dirs


def cmd_campaign_status(args: argparse.Namespace) -> int:
    from .campaign import bar_text, run_status

    statuses = [run_status(d) for d in campaign_run_dirs(args.run_dirs)]
    if args.json:
        print(json.dumps([s.as_dict() for s in statuses]))
        return 0
    # exp.: steps of experience, a warm start's chain counted; ref len: the reference run at the
    # same steps of experience, beside train len; to go: hours to the step budget at the recent rate;
    # flat: the memory's saturation at the last validation (vsearch campaign health), ! where saturated
    print(f"{'run':<28}{'steps':>10}{'exp.':>8}{'hours':>7}{'to go':>7}{'train len':>10}{'ref len':>8}{'val len (succ)':>16}"
          f"{'argmax len (succ)':>19}{'best SPL':>9}{'flat':>6}  bar")
    for s in statuses:
        v = s.validation
        val = "-" if not v else f"{v['sampled_length']:.1f} ({v['sampled_success']:.2f})"
        arg = "-" if not v else f"{v['argmax_length']:.1f} ({v['argmax_success']:.2f})"
        best = f"{s.best['sampled_spl']:.3f}" if s.best else "-"
        ref = "-" if s.reference_length is None else f"{s.reference_length:.1f}"
        to_go = "-" if s.hours_left is None else f"{s.hours_left:.1f}"
        experience = "?" if s.steps_before is None else f"{(s.steps_before + s.global_step) / 1e6:.2f}M"
        print(f"{s.run_dir.name:<28}{s.global_step:>10,}{experience:>8}{s.wall_hours:>7.2f}{to_go:>7}{s.train_length:>10.1f}{ref:>8}{val:>16}{arg:>19}"
              f"{best:>9}{_flat_text(v):>6}  {bar_text(s)}")
    return 0


def _flat_text(validation: dict[str, float]) -> str:
    """The last validation's memory saturation, '!' at SATURATED; '-' for rows written before it was logged."""
    from ..agents.health import SATURATED

    flat = validation.get("health_saturation", math.nan)
    return "-" if math.isnan(flat) else f"{flat:.0%}" + ("!" if flat >= SATURATED else "")


def _committed_version(path: Path) -> str | None:
    """The last commit that touched `path`, if the file in the tree is exactly that commit's version."""
    import subprocess

    def git(*cmd: str) -> str:
        out = subprocess.run(["git", *cmd], capture_output=True, text=True, cwd=path.parent)
        return out.stdout.strip() if out.returncode == 0 else ""

    if git("status", "--porcelain", "--", path.name):
        return None  # changed since its last commit, or never committed
    return git("log", "-1", "--format=%H", "--", path.name) or None


def cmd_campaign_archive(args: argparse.Namespace) -> int:
    from .campaign import archive_run

    runs = campaign_run_dirs(args.run_dirs)
    for run in runs:
        resumable = (Path(run) / "checkpoint.pt").is_file()
        entries = archive_run(run, keep=args.keep, commit_of=_committed_version)
        freed = sum(e["bytes"] for e in entries.values())
        print(f"{run}: {', '.join(sorted(entries)) or 'nothing'} archived ({freed / 1e6:.1f} MB out of the tree)")
        if resumable and not (Path(run) / "checkpoint.pt").exists() and "checkpoint.pt" not in entries:
            print(f"{run}: checkpoint.pt deleted, not archived: the run is finished (agent.pt) and resumes nothing")
    return 0


MAX_HEALTH_EPISODES, MAX_HEALTH_STEPS = 1000, 1000  # the step limit of an episode


def cmd_campaign_health(args: argparse.Namespace) -> int:
    """Is each network's memory still working? Numbers from its own play on validation levels."""
    pin_evaluation_threads()
    from .health import SATURATED, health_report

    # one engine plays every level at once, so the batch is bounded like a memory budget
    if not (1 <= args.episodes <= MAX_HEALTH_EPISODES and 1 <= args.steps <= MAX_HEALTH_STEPS):
        raise CliError(f"--episodes must be 1..{MAX_HEALTH_EPISODES} and --steps 1..{MAX_HEALTH_STEPS} "
                       f"(got {args.episodes} and {args.steps})")
    reports = health_report(args.paths, episodes=args.episodes, steps=args.steps)
    if args.json:
        print(json.dumps({"saturated_at": SATURATED, "episodes": args.episodes, "steps": args.steps,
                          "files": [r.as_dict() for r in reports]}))
        return 0
    print(f"{args.episodes} validation levels x {args.steps} sampled steps; saturation: the share of the memory's "
          f"gates (temporal) or write (spatial) with a derivative below 1 % of its peak; flagged at >= {SATURATED}")
    print(f"{'file':<48} {'steps':>10} {'features':>8} {'live':>5} {'saturation':>10} {'policy spread':>13} "
          f"{'value spread':>12} {'entropy':>7}")
    for r in reports:
        steps = f"{r.global_step:,}" if r.global_step is not None else "-"
        flag = "  SATURATED" if r.saturated else ""
        print(f"{r.source[-48:]:<48} {steps:>10} {r.feature_mean:>8.3f} {r.live_units:>5.2f} {r.saturation:>10.3f} "
              f"{r.policy_spread:>13.4f} {r.value_spread:>12.4f} {r.entropy:>7.3f}{flag}")
    return 0


def _git_show(commit: str, path: str) -> bytes:
    import subprocess

    out = subprocess.run(["git", "show", f"{commit}:{path}"], capture_output=True)
    if out.returncode != 0:
        raise CliError(f"git cannot read {path} at {commit} ({out.stderr.decode().strip()}); in a --depth 1 clone, "
                       f"fetch it first: git fetch --depth 1 origin {commit}")
    return out.stdout


def cmd_campaign_restore(args: argparse.Namespace) -> int:
    from .campaign import read_archive, restore_run

    for run in campaign_run_dirs(args.run_dirs):
        names = args.files or [n for n in read_archive(run) if not (Path(run) / n).is_file()]
        restored = restore_run(run, names, show=_git_show)
        print(f"{run}: {', '.join(restored) or 'nothing to restore (already in the tree)'}")
    return 0


def cmd_campaign_plot(args: argparse.Namespace) -> int:
    from .campaign import plot_run

    out = Path(args.out)
    runs = campaign_run_dirs(args.run_dirs)
    for run in runs:
        print(plot_run(run, out / f"{Path(run).name}.png" if len(runs) > 1 or out.suffix != ".png" else out))
    return 0


def cmd_campaign_ship(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from ..thesis import SHIPPED_TABLE
    from .campaign import ship

    if args.runs < 1:
        raise CliError("--runs must be at least 1")
    if not args.candidates and not (Path(args.run_dir) / "best.pt").is_file():
        raise CliError(f"{args.run_dir} has no best.pt: train it with --validate-every N first")
    if args.validation_episodes is not None and not args.candidates:
        raise CliError("--validation-episodes rescores --candidates; give them too (e.g. --candidates best.pt checkpoint.pt)")
    if args.by == "length" and not args.candidates:
        raise CliError("--by length scores files afresh on the validation levels; name them with --candidates "
                       "(e.g. --candidates best.pt checkpoint.pt): best.pt was chosen by SPL")
    pin_evaluation_threads()  # the shipped figures do not move with the core count (docs/RULES.md §4.5)
    # the bar counts the sampled test episodes, the bulk of the work (validation and argmax play come before and after)
    with tqdm(total=NUM_TEST_LEVELS * args.runs, desc=f"ship {Path(args.run_dir).name}", unit="ep", file=sys.stderr,
              disable=args.quiet) as bar:
        result = ship(args.run_dir, force=args.force, runs=args.runs, progress=bar.update,
                      table_json=None if args.no_table else SHIPPED_TABLE,
                      candidates=args.candidates or (), validation_episodes=args.validation_episodes, by=args.by)
    print(json.dumps(result))
    return 0 if result["shipped"] else 1


def _num(value: float | None, digits: int) -> str:
    """A figure, or '-' where there is none (a length when no episode was won)."""
    return "-" if value is None or value != value else f"{value:.{digits}f}"


def cmd_campaign_seeds(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from ..experiments.verdicts import difference_text
    from ..thesis import SHIPPED_TABLE
    from .seeds import score_row, ship_row

    if args.validation_episodes < 1:
        raise CliError("--validation-episodes must be at least 1")
    runs = campaign_run_dirs(args.run_dirs)
    pin_evaluation_threads()
    # the bar counts candidate files scored on validation (the test play of --ship follows)
    with tqdm(total=len(runs) * (len(args.candidates) if args.candidates else 2), desc="seeds on validation", unit="file", file=sys.stderr,
              disable=args.quiet) as bar:
        kwargs = {"candidates": args.candidates, "validation_episodes": args.validation_episodes,
                  "on_scored": bar.update}
        if args.ship:
            test_bar = None

            def on_test_episodes(n: int) -> None:
                # the test play starts once validation is done: its own bar over every sampled episode, each
                # seed's test play, then the seeds and the bar baseline paired on the test and the fresh block
                nonlocal test_bar
                if test_bar is None:
                    bar.close()
                    total = (len(runs) * NUM_TEST_LEVELS + (len(runs) + 1) * (NUM_TEST_LEVELS + NUM_FRESH_LEVELS)) * args.runs
                    test_bar = tqdm(total=total, desc="seeds on test and fresh", unit="ep", file=sys.stderr,
                                    disable=args.quiet)
                test_bar.update(n)

            try:
                result = ship_row(runs, runs=args.runs, table_json=None if args.no_table else SHIPPED_TABLE,
                                  progress=on_test_episodes, **kwargs)
            finally:
                if test_bar is not None:
                    test_bar.close()
            row = result["seeds"] if isinstance(result.get("seeds"), dict) else result
        else:
            result = row = score_row(runs, **kwargs)
    if args.json:
        print(json.dumps(result))
        return 0 if result.get("shipped", True) else 1
    print(f"{row['env']} {row['agent']}, recipe {row['recipe']}; {row['validation_episodes']} validation levels "
          f"({row['validation_levels']}), sampled play")
    print(f"{'run':<28}{'seed':>5}{'steps':>12}{'budget':>12}  {'file':<14}{'SPL':>7}{'success':>9}{'length':>8}"
          + ("" if not args.ship else f"{'test length':>13}"))
    for s in row["seeds"]:
        v = s["validation"]
        test = "" if "test" not in s else f"{_num(s['test']['length']['mean'], 1):>13}"
        print(f"{Path(s['run']).name:<28}{s['seed']:>5}{s['trained_steps']:>12,}{s['budget'] or 0:>12,}  {s['file']:<14}"
              f"{v['spl']:>7.3f}{v['success']:>9.3f}{_num(v['length'], 1):>8}{test}")
    val = row["validation"]
    print(f"over {len(row['seeds'])} seeds (mean ± std): SPL {_fmt(val['spl'], 3)}, success "
          f"{_fmt(val['success'], 3)}, length {_fmt(val['length'], 1)}")
    if "test" in row:
        t = row["test"]
        print(f"test, over seeds: SPL {_fmt(t['spl'], 3)}, success {_fmt(t['success'], 3)}, "
              f"length {_fmt(t['length'], 1)}")
    for v in row.get("verdicts", {}).values():
        print(f"against {v['bar']} on {v['levels']} (paired, 95 % CI): "
              + "; ".join(f"{m} {difference_text(v[m], 1 if m == 'length' else 3)}" for m in ("length", "spl", "success")))
    ships = row["ships"]
    print(f"rule: {row['rule']}")
    print("ships: " + ("none (no seed has the bar's success)" if ships is None else
                       f"{Path(ships['run']).name}/{ships['file']}")
          + ("" if row["final"] else " — not final: the row needs every seed at its budget (and 3 seeds) to ship"))
    if args.ship and not result.get("shipped"):
        print(f"not shipped: {result.get('reason')}", file=sys.stderr)
        return 1
    return 0


def cmd_agents_export(args: argparse.Namespace) -> int:
    """A playing copy of a checkpoint: weights only (float16 by default), loadable anywhere an agent is."""
    import torch

    from ..agents.checkpoint import export_policy, load_checkpoint

    src, out = Path(args.checkpoint), Path(args.out)
    if not src.is_file():
        raise CliError(f"no checkpoint at {src}")
    if out.resolve() == src.resolve():
        raise CliError("--out must differ from the checkpoint: the export drops its training state")
    try:
        path = export_policy(src, out, dtype=torch.float16 if args.dtype == "float16" else torch.float32)
    except (KeyError, ValueError, RuntimeError) as err:
        raise CliError(str(err)) from None
    ckpt = load_checkpoint(path)
    print(json.dumps({"file": str(path), "bytes": path.stat().st_size, "env": ckpt["env"], "kind": ckpt["kind"],
                      "global_step": ckpt["global_step"], "from": str(src), "from_bytes": src.stat().st_size}))
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("train", help="train a temporal or spatial agent with recurrent PPO")
    add_env_args(p)
    p.add_argument("--agent", required=True, choices=AGENT_KINDS, help="memory core")
    p.add_argument("--out", default=None, help="run directory (default runs/ENV_AGENT_sSEED_TIME)")
    p.add_argument("--resume", action="store_true",
                   help="continue the run in --out exactly where its checkpoint.pt stopped (--steps may grow; the LR schedule keeps its first budget)")
    p.add_argument("--recipe", default=None, metavar="TOML",
                   help="start from a recipe's PPO settings (campaign/recipes/*.toml); flags given as well override it")
    p.add_argument("--test-episodes", "--eval-episodes", dest="test_episodes", type=int, default=0,
                   help="test levels to score at the end (default 0: test levels are measured once, when a result is final)")
    p.add_argument("--test-runs", "--eval-runs", dest="test_runs", type=int, default=1, help="sampled runs of that test score")
    add_quiet_option(p)
    _add_config_args(p)
    p.set_defaults(func=cmd_train)

    camp = subparsers.add_parser("campaign", help="the training campaign behind the shipped policies (scripts/campaign.sh)")
    camp_sub = camp.add_subparsers(dest="campaign_command", required=True, metavar="COMMAND")
    st = camp_sub.add_parser("status", help="steps, hours (done and to go), training and validation lengths of each run, and its bar")
    st.add_argument("run_dirs", nargs="+", help="campaign run directories, e.g. campaign/*")
    add_json_option(st)
    st.set_defaults(func=cmd_campaign_status)
    pl = camp_sub.add_parser("plot", help="length and success against env steps, beside the thesis's reference run")
    pl.add_argument("run_dirs", nargs="+", help="campaign run directories")
    pl.add_argument("--out", required=True, help="a PNG path (one run) or a folder (one PNG per run)")
    pl.set_defaults(func=cmd_campaign_plot)
    sh = camp_sub.add_parser("ship", help="ship a run's best.pt (chosen on validation levels) and measure it on the test levels")
    sh.add_argument("run_dir", help="a campaign run directory with best.pt")
    sh.add_argument("--force", action="store_true", help="ship even if the shipped policy scores better on validation")
    sh.add_argument("--runs", type=int, default=NUM_TEST_RUNS, help="sampled test runs (argmax play gets one)")
    sh.add_argument("--no-table", action="store_true",
                    help="leave the shipped Table 4.1 (vsearch_core/experiments/results) as it is; by default the "
                         "policy's row there is replaced by this measurement")
    sh.add_argument("--candidates", nargs="+", metavar="FILE",
                    help="files of the run to score afresh on the validation levels, the best of which ships instead "
                         "of best.pt (e.g. best.pt checkpoint.pt)")
    sh.add_argument("--validation-episodes", type=int, default=None,
                    help="validation levels for --candidates and the shipped policy (default: the run's "
                         "validation_episodes); more levels pick with less luck")
    sh.add_argument("--by", choices=["spl", "length"], default="spl",
                    help="what beats on validation: spl (the thesis's measure, and how training picks best.pt; the "
                         "default) or length (the bar's own measure: the shortest mean length among weights with the bar's "
                         "success, e.g. 0.98; needs --candidates)")
    add_quiet_option(sh)
    sh.set_defaults(func=cmd_campaign_ship)
    se = camp_sub.add_parser("seeds", help="a row's training seeds on the validation levels: each seed's figures, their "
                                            "mean ± std, and the seed the shipping rule picks; --ship ships it")
    se.add_argument("run_dirs", nargs="+", help="the row's seed runs, one recipe, e.g. campaign/gaussian_spatial_s2?")
    se.add_argument("--candidates", nargs="+", default=None, metavar="FILE",
                    help="each seed's files to score; a seed stands by its best (default: best.pt and its latest "
                         "weights, agent.pt once the seed is at its budget, else checkpoint.pt)")
    se.add_argument("--validation-episodes", type=int, default=300,
                    help="validation levels each file plays (default 300, the shipping rule's)")
    se.add_argument("--ship", action="store_true",
                    help="once every seed is at its budget: ship the rule's seed and measure every seed on the test "
                         "levels, once; metrics.json records them under the row's `seeds` key")
    se.add_argument("--runs", type=int, default=NUM_TEST_RUNS, help="sampled test runs with --ship")
    se.add_argument("--no-table", action="store_true", help="with --ship, leave the shipped Table 4.1 as it is")
    add_json_option(se)
    add_quiet_option(se)
    se.set_defaults(func=cmd_campaign_seeds)
    ar = camp_sub.add_parser("archive", help="take a finished run's checkpoints out of the tree; archive.json keeps "
                                             "their steps, chain facts and the commit that restores each")
    ar.add_argument("run_dirs", nargs="+", help="campaign run directories that no longer train")
    ar.add_argument("--keep", nargs="+", default=[], metavar="FILE", choices=ARCHIVED_FILES_CHOICES,
                    help="files to leave in the tree (e.g. best.pt)")
    ar.set_defaults(func=cmd_campaign_archive)
    he = camp_sub.add_parser("health", help="has a network's memory gone numb? encoder scale, the memory's saturated "
                                            "nonlinearities and how much the policy depends on what it sees, beside an "
                                            "untrained network (validation levels)")
    he.add_argument("paths", nargs="+", help="weights files, or run directories (their best.pt, checkpoint.pt, agent.pt)")
    he.add_argument("--episodes", type=int, default=32, help="validation levels played at once (default 32)")
    he.add_argument("--steps", type=int, default=64, help="sampled steps on each (default 64)")
    add_json_option(he)
    he.set_defaults(func=cmd_campaign_health)
    rs = camp_sub.add_parser("restore", help="bring archived checkpoints back from the history (checked by SHA-256), "
                                             "e.g. a run paused between pieces; scripts/campaign.sh does it itself")
    rs.add_argument("run_dirs", nargs="+", help="campaign run directories with an archive.json")
    rs.add_argument("--files", nargs="+", default=None, metavar="FILE", choices=ARCHIVED_FILES_CHOICES,
                    help="which archived files (default: every one archive.json lists that is not in the tree)")
    rs.set_defaults(func=cmd_campaign_restore)

    agents = subparsers.add_parser("agents", help="trained agents' checkpoints")
    agents_sub = agents.add_subparsers(dest="agents_command", required=True)
    ex = agents_sub.add_parser("export", help="a small playing copy of a checkpoint (no optimiser or RNG state), "
                                              "as the shipped policies are")
    ex.add_argument("checkpoint", help="checkpoint.pt, best.pt or agent.pt of a run")
    ex.add_argument("--out", required=True, help="the file to write (e.g. my_policy.pt); upload it with POST /api/policies")
    ex.add_argument("--dtype", choices=["float16", "float32"], default="float16", help="weights' type (default float16)")
    ex.set_defaults(func=cmd_agents_export)

    plot = subparsers.add_parser("plot", help="figures from training runs")
    plot_sub = plot.add_subparsers(dest="plot_command", required=True, metavar="FIGURE")
    c = plot_sub.add_parser("curves", help="learning curves, mean ± std over runs (thesis Appendix A)")
    c.add_argument("run_dirs", nargs="+", help="run directories holding progress.csv and config.json")
    c.add_argument("--out", required=True, help="PNG path to write")
    c.add_argument("--metric", default="episode_return", choices=("episode_return", "episode_length", "success"), help="what to plot")
    c.add_argument("--points", type=int, default=100, help="steps on the common x grid")
    c.add_argument("--smooth", type=int, default=10, help="trailing mean over this many iterations of each run (1: raw)")
    c.set_defaults(func=cmd_plot_curves)
    ln = plot_sub.add_parser("lengths", help="episode lengths' spread, agent beside agent on the same levels "
                                             "(is a mean a tail?)")
    add_env_args(ln)
    ln.add_argument("--agents", nargs="+", required=True,
                    help="baselines, shipped policies or checkpoints; the first is the one the others are set against")
    add_protocol_args(ln)
    ln.add_argument("--out", required=True, help="PNG path to write")
    add_json_option(ln)
    add_quiet_option(ln)
    ln.set_defaults(func=cmd_plot_lengths)
