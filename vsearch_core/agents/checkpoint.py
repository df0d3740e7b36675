"""Checkpoint files: weights plus everything needed to play them (env, grid, levels, architecture).

A checkpoint is a `torch.save`d dict of plain values and tensors, loadable with
`weights_only=True`:
    format "vsearch-agent", version, package, kind, arch, env, grid, train_levels,
    config (the PPO config as a dict), global_step, state_dict, and optionally
    training (optimizer, reward normaliser and RNG states, for `--resume`).
"""

from __future__ import annotations

import pickle
import zipfile
from pathlib import Path
from typing import Any

import torch

from ..envs.specs import EnvSpec, SpecError
from .actor_critic import AGENT_KINDS, ActorCritic

FORMAT = "vsearch-agent"
VERSION = 1
_REQUIRED = ("kind", "arch", "env", "grid", "state_dict")


def _package_version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("vsearch")
    except PackageNotFoundError:  # an uninstalled checkout still saves
        return "unknown"


def save_checkpoint(
    path: str | Path,
    agent: ActorCritic,
    *,
    env: str,
    train_levels: int | None,
    config: dict[str, Any],
    global_step: int,
    training: dict[str, Any] | None = None,
    dtype: torch.dtype = torch.float32,
) -> Path:
    """Write atomically (temp file, then rename), so a crash never leaves half a checkpoint."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    payload = {
        "format": FORMAT,
        "version": VERSION,
        "package": _package_version(),
        "kind": agent.kind,
        "arch": dict(agent.arch),
        "env": env,
        "grid": list(agent.grid),
        "train_levels": train_levels,
        "config": dict(config),
        "global_step": int(global_step),
        "state_dict": {k: v.detach().to("cpu", dtype if v.is_floating_point() else v.dtype) for k, v in agent.state_dict().items()},
    }
    if training is not None:
        payload["training"] = training
    tmp = path.with_suffix(path.suffix + ".tmp")
    torch.save(payload, tmp)
    tmp.replace(path)
    return path


def load_checkpoint(path: str | Path, map_location: str | torch.device = "cpu") -> dict[str, Any]:
    """Read and validate a checkpoint; anything unreadable raises SpecError with the path in it."""
    path = Path(path)
    if not path.is_file():
        raise SpecError(f"checkpoint {path} does not exist")
    try:
        ckpt = torch.load(path, map_location=map_location, weights_only=True)
    except (OSError, EOFError, RuntimeError, ValueError, KeyError, TypeError, AttributeError, IndexError,
            pickle.UnpicklingError, zipfile.BadZipFile) as err:  # what a truncated, corrupt or foreign file raises
        raise SpecError(f"checkpoint {path} is corrupt or not a vsearch checkpoint ({type(err).__name__}: {err})") from None
    if not isinstance(ckpt, dict) or ckpt.get("format") != FORMAT:
        raise SpecError(f"{path} is not a vsearch agent checkpoint (no '{FORMAT}' format tag)")
    if int(ckpt.get("version", -1)) > VERSION:
        raise SpecError(f"checkpoint {path} has format version {ckpt.get('version')}; this vsearch reads up to {VERSION}")
    missing = [k for k in _REQUIRED if k not in ckpt]
    if missing or ckpt["kind"] not in AGENT_KINDS:
        raise SpecError(f"checkpoint {path} is incomplete (missing {missing or 'a known kind'})")
    return ckpt


def check_compatible(ckpt: dict[str, Any], spec: EnvSpec, source: str = "checkpoint") -> None:
    """A checkpoint plays only the env and grid it was trained for."""
    grid = tuple(int(g) for g in ckpt["grid"])
    if ckpt["env"] != spec.name or grid != spec.grid:
        raise SpecError(
            f"{source} was trained on {ckpt['env']} {grid[0]}x{grid[1]}, "
            f"not {spec.name} {spec.grid[0]}x{spec.grid[1]}; pass --env {ckpt['env']}"
            + ("" if grid == tuple(spec.grid) else f" --grid {grid[0]}x{grid[1]}")
        )


def agent_from_checkpoint(ckpt: dict[str, Any], device: str | torch.device = "cpu") -> ActorCritic:
    """Rebuild the network and load its weights (stored float16 weights come back float32)."""
    agent = ActorCritic(ckpt["kind"], tuple(ckpt["grid"]), ckpt["arch"])
    state = {k: v.float() if v.is_floating_point() else v for k, v in ckpt["state_dict"].items()}
    try:
        agent.load_state_dict(state)
    except RuntimeError as err:
        raise SpecError(f"checkpoint weights do not fit the {ckpt['kind']} architecture {ckpt['arch']}: {err}") from None
    return agent.to(device)


def export_policy(src: str | Path, dst: str | Path, dtype: torch.dtype = torch.float16) -> Path:
    """A small playing copy of a checkpoint: no optimiser or RNG state, weights in `dtype`."""
    ckpt = load_checkpoint(src)
    agent = agent_from_checkpoint(ckpt)
    return save_checkpoint(
        dst, agent, env=ckpt["env"], train_levels=ckpt["train_levels"], config=ckpt["config"],
        global_step=ckpt["global_step"], dtype=dtype,
    )
