"""`vsearch campaign health`: has a network's memory gone numb?

The figures (vsearch_core/agents/health.py says what each measures) for weight files and run
directories, with an untrained network of the same architecture measured beside them, so each
figure has its starting point: at initialisation the policy is nearly uniform by design (the
actor's weights start at std 0.01), so a small `policy_spread` alone means nothing; saturation
does.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import torch

from ..agents.checkpoint import load_checkpoint
from ..agents.health import HEALTH_LEVELS, HEALTH_STEPS, SATURATED, Health, measure
from ..envs.specs import SpecError, make_spec, validation_levels

__all__ = ["RUN_FILES", "SATURATED", "Health", "health_report", "measure", "weight_files"]

RUN_FILES = ("best.pt", "checkpoint.pt", "agent.pt")


def weight_files(paths: Sequence[str | Path]) -> list[Path]:
    """Files as given; a run directory stands for its best.pt, checkpoint.pt and agent.pt."""
    out = []
    for raw in paths:
        path = Path(raw)
        if path.is_dir():
            found = [path / name for name in RUN_FILES if (path / name).is_file()]
            if not found:
                raise SpecError(f"{path} holds none of {', '.join(RUN_FILES)}; an archived run needs "
                                f"`vsearch campaign restore {path}` first")
            out += found
        elif path.is_file():
            out.append(path)
        else:
            raise SpecError(f"no weights file or run directory at {path}")
    return out


def health_report(paths: Sequence[str | Path], *, episodes: int = HEALTH_LEVELS, steps: int = HEALTH_STEPS, seed: int = 0) -> list[Health]:
    """Each file's health, then an untrained network's for each architecture among them."""
    from ..agents.actor_critic import ActorCritic
    from ..agents.checkpoint import agent_from_checkpoint

    levels = validation_levels(episodes)
    reports, baselines = [], {}
    for path in weight_files(paths):
        ckpt = load_checkpoint(path)
        spec = make_spec(ckpt["env"], tuple(int(g) for g in ckpt["grid"]))
        reports.append(measure(agent_from_checkpoint(ckpt), spec, levels, steps=steps, seed=seed,
                               source=str(path), global_step=ckpt.get("global_step")))
        key = (ckpt["kind"], spec.name, spec.grid, repr(sorted(ckpt["arch"].items())))
        baselines.setdefault(key, (spec, ckpt))
    for (kind, name, grid, _), (spec, ckpt) in baselines.items():
        torch.manual_seed(seed)
        untrained = ActorCritic(kind, grid, ckpt["arch"])
        reports.append(measure(untrained, spec, levels, steps=steps, seed=seed,
                               source=f"untrained {name} {kind} {grid[0]}x{grid[1]}"))
    return reports
