"""Figs 4.1 and 4.2 as Ray sweeps: one training per Ray task, resumable, with held-out curves.

Every trial is a plain `ppo.train` run in its own directory, from a recipe per agent when one
is given (`--recipe spatial=campaign/recipes/gaussian_spatial.toml`: its PPO settings, with the
sweep's env, grid, training-set size, seed and budget). Training scores the live agent on
held-out validation levels every `heldout_every` steps (never the test levels, docs/RULES.md
§4.5), into `validation.csv`, next to the training-level curve in `progress.csv`;
`vsearch experiment plot` draws both. A trial whose directory holds `result.json` reached its
budget and is skipped (its weights may be archived: the figures need only the CSVs); one with
only `checkpoint.pt` resumes, so an interrupted sweep picks up where it stopped.
"""

from __future__ import annotations

import json
import os
from dataclasses import asdict
from pathlib import Path
from typing import Any

from ..agents.kinds import AGENT_KINDS

SCALING_GRIDS = (10, 15, 20)
GENERALIZATION_LEVELS = (500, 1000, 5000, 10000, None)  # None: the unlimited training set
AGENTS = AGENT_KINDS
HELDOUT_EVERY = 100_000
"""steps between held-out scores: the campaign's validation cadence"""


def trial_name(cfg: dict[str, Any]) -> str:
    grid = cfg.get("grid") or "default"
    levels = cfg.get("train_levels") or "all"
    return f"{cfg['env']}-{cfg['agent']}-g{grid}-n{levels}-s{cfg['seed']}"


def _trial(agent: str, seed: int, steps: int, recipes: dict[str, dict] | None, overrides: dict, **cell) -> dict:
    """A trial's PPO settings: the agent's recipe, then the sweep's overrides, then its cell, seed and budget."""
    recipe = {k: v for k, v in (recipes or {}).get(agent, {}).items() if k not in ("env", "grid", "train_levels")}
    return {**recipe, **overrides, **cell, "agent": agent, "seed": seed, "total_timesteps": steps}


def scaling_trials(seeds: int, steps: int, grids=SCALING_GRIDS, agents=AGENTS, recipes=None, **overrides) -> list[dict]:
    return [_trial(a, s, steps, recipes, overrides, env="gaussian", grid=g)
            for g in grids for a in agents for s in range(1, seeds + 1)]


def generalization_trials(seeds: int, steps: int, sizes=GENERALIZATION_LEVELS, agents=AGENTS, recipes=None,
                          **overrides) -> list[dict]:
    return [_trial(a, s, steps, recipes, overrides, env="terrain", train_levels=n)
            for n in sizes for a in agents for s in range(1, seeds + 1)]


def run_trial(cfg: dict[str, Any], out_dir: str) -> dict[str, Any]:
    """Train one configuration (resuming if it was interrupted); training logs the held-out curve."""
    import torch

    from ..agents.ppo import PPOConfig, train

    torch.set_num_threads(1)  # one Ray CPU per trial
    out = Path(out_dir)
    if (out / "result.json").is_file():  # written when the budget is reached, never by an interrupted piece
        return {"trial": out.name, "status": "done-before", **json.loads((out / "result.json").read_text())}
    config = PPOConfig.from_dict(cfg)
    resume = (out / "checkpoint.pt").is_file()
    _, final, interrupted = train(config, out, resume=resume)
    result = {"config": asdict(config), "final": {k: final.get(k) for k in ("global_step", "episode_length", "success")}}
    ran_at = {"niceness": os.nice(0)}  # the priority it trained at (run_sweep's worker_niceness)
    if interrupted:
        return {"trial": out.name, "status": "interrupted", **result, **ran_at}
    (out / "result.json").write_text(json.dumps(result))
    return {"trial": out.name, "status": "resumed" if resume else "trained", **result, **ran_at}


def run_sweep(trials: list[dict], out_dir: Path, *, address: str | None = None, cpus_per_trial: float = 1.0,
              parallel: int | None = None, progress=None) -> list[dict]:
    """Run every trial as a Ray task; local Ray by default (`parallel` trials at once, default one
    per core), a cluster with `address`."""
    from ..extras import require

    ray = require("ray", "sweeps", "vsearch experiment (trials as Ray tasks)")

    out_dir.mkdir(parents=True, exist_ok=True)
    if not ray.is_initialized():
        local = {"num_cpus": int(parallel * cpus_per_trial)} if parallel and address is None else {}
        if address is None:
            # Ray starts its workers at nice 15, so a trial got a sliver of a core beside anything at
            # the default priority (a campaign seed's trainer, a test run: 200 steps/s, not 1,200);
            # the trials are the work, so they run at the driver's own priority
            local["_system_config"] = {"worker_niceness": 0}
        ray.init(address=address, include_dashboard=False, log_to_driver=False, configure_logging=False, **local)
    from ..agents.training_run import StopFlag

    remote = ray.remote(num_cpus=cpus_per_trial)(run_trial)
    pending = {remote.remote(cfg, str(out_dir / trial_name(cfg))): cfg for cfg in trials}
    results = []
    # SIGTERM/SIGINT to the sweep ends its piece: a queued trial never starts, and a running one
    # is interrupted (Ray raises the interrupt in the task, where the trainer's StopFlag turns it
    # into a checkpoint and a return), so the next piece resumes every trial where it stopped
    with StopFlag() as stop:
        cancelled = False
        while pending:
            if stop.raised is not None and not cancelled:
                for ref in pending:
                    ray.cancel(ref)
                cancelled = True
            ready, _ = ray.wait(list(pending), num_returns=1, timeout=1.0)
            for ref in ready:
                cfg = pending.pop(ref)
                try:
                    results.append(ray.get(ref))
                except ray.exceptions.TaskCancelledError:
                    # a trial's files say where it stands: a checkpoint, or nothing if it never started
                    name = trial_name(cfg)
                    started = (out_dir / name / "checkpoint.pt").is_file()
                    results.append({"trial": name, "status": "interrupted" if started else "not started"})
                if progress is not None:
                    progress(results[-1])
    (out_dir / "sweep.json").write_text(json.dumps(results, indent=2, default=str))
    return results
