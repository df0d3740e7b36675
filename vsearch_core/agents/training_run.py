"""What a training run keeps in its directory, and how it stops: the parts of `ppo.train` that are not PPO.

- `Checkpointer`: checkpoint.pt (the exact training state `--resume` continues from), best.pt,
  agent.pt, and when checkpoint.pt is due;
- `RunLogger`: config.json, progress.csv, validation.csv and TensorBoard, with the CSV rows
  written after the checkpoint dropped on resume (the resumed run writes them again, identically),
  and pieces.csv: one row per start or resume, saying on what machine and in what arithmetic
  that piece trained (a run's pieces may run on different CPUs);
- `StopFlag`: SIGTERM/SIGINT end the run after its iteration, with a checkpoint.
"""

from __future__ import annotations

import csv
import json
import math
import platform
import signal
import sys
import threading
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import torch

from ..engine import SearchEngine
from ..envs.specs import EnvSpec, SpecError
from .actor_critic import ActorCritic
from .checkpoint import agent_from_checkpoint, load_checkpoint, save_checkpoint
from .config import PPOConfig
from .encoder import bf16_runs, native_bf16

CSV_FIELDS = (
    "global_step", "iteration", "wall_s", "episodes", "episode_return", "episode_length", "success", "sps", "rollout_sps",
    "rollout_s", "update_s", "learning_rate", "value_loss", "policy_loss", "entropy", "approx_kl", "clipfrac",
    "explained_variance",
)
VALIDATION_FIELDS = (
    "global_step", "iteration", "wall_s", "sampled_spl", "sampled_success", "sampled_length",
    "argmax_spl", "argmax_success", "argmax_length",
    # the memory's health at the same step (vsearch_core/agents/health.py; empty in rows written before it)
    "health_feature_mean", "health_live_units", "health_saturation", "health_policy_spread",
    "health_value_spread", "health_entropy",
)


@dataclass
class RunState:
    """The counters of a run that checkpoint.pt carries besides the tensors."""

    global_step: int = 0
    iteration: int = 0  # iterations done
    schedule_iterations: int = 1  # the learning-rate schedule's length, fixed by the budget of the first part
    wall_s: float = 0.0  # training seconds over all parts, up to the last finished iteration
    best_spl: float = -math.inf  # the best validation sampled SPL so far, the one best.pt holds
    last_validated: int = 0  # global_step of the last validation


class Checkpointer:
    """Saves and loads the exact training state; owns the checkpoint.pt format, best.pt, agent.pt and the cadence."""

    def __init__(self, out: Path, config: PPOConfig, spec: EnvSpec, agent: ActorCritic, optimizer: torch.optim.Optimizer,
                 normalizer: Any, engine: SearchEngine):
        self.out, self.config, self.spec = out, config, spec
        self.agent, self.optimizer, self.normalizer, self.engine = agent, optimizer, normalizer, engine
        self.path = out / "checkpoint.pt"
        self._last_save = time.perf_counter()

    def load(self, device: torch.device) -> tuple[RunState, dict[str, Any] | None]:
        """Restore weights, optimiser, normaliser, torch RNG and engine; returns the counters and the rollout's carry.

        The carry is None for a checkpoint from before episodes were carried over: only its
        level RNG was kept, so episodes start afresh.
        """
        ckpt = load_checkpoint(self.path, map_location="cpu")
        if "training" not in ckpt:
            raise SpecError(f"{self.path} holds no training state to resume from")
        self.agent.load_state_dict(agent_from_checkpoint(ckpt, device).state_dict())
        training = ckpt["training"]
        self.optimizer.load_state_dict(training["optimizer"])
        self.normalizer.load_state_dict(training["normalizer"])
        torch.set_rng_state(training["torch_rng"])
        run = RunState(
            global_step=int(ckpt["global_step"]),
            iteration=int(training["iteration"]),
            schedule_iterations=int(training.get("schedule_iterations", self.config.num_iterations)),
            wall_s=float(training.get("wall_s", 0.0)),
            best_spl=float(training.get("best_spl", -math.inf)),
            last_validated=int(training.get("last_validated", 0)),
        )
        if "engine" not in training:
            self.engine.rng.bit_generator.state = training["engine_rng"]
            return run, None
        self.engine.load_state_dict(training["engine"])
        return run, training["carry"]

    def due(self, run: RunState) -> bool:
        """Every `checkpoint_every` iterations, and whenever `checkpoint_minutes` have passed since the last save."""
        every, minutes = self.config.checkpoint_every, self.config.checkpoint_minutes
        return run.iteration % every == 0 or time.perf_counter() - self._last_save >= 60 * minutes

    def save(self, run: RunState, carry: dict[str, Any]) -> None:
        """Write checkpoint.pt: everything a resumed run needs to go on as if it had never stopped."""
        training = {
            "optimizer": self.optimizer.state_dict(),
            "normalizer": self.normalizer.state_dict(),
            "torch_rng": torch.get_rng_state(),
            "engine": self.engine.state_dict(),
            "carry": carry,
            "iteration": run.iteration,
            "schedule_iterations": run.schedule_iterations,
            "wall_s": run.wall_s,
            "best_spl": run.best_spl,
            "last_validated": run.last_validated,
        }
        self._save(self.path, run.global_step, training)
        self._last_save = time.perf_counter()

    def save_weights(self, name: str, global_step: int) -> None:
        """Write the weights alone (best.pt, agent.pt): a file to play, not to resume."""
        self._save(self.out / name, global_step, None)

    def _save(self, path: Path, global_step: int, training: dict[str, Any] | None) -> None:
        save_checkpoint(path, self.agent, env=self.spec.name, train_levels=self.config.train_levels,
                        config=asdict(self.config), global_step=global_step, training=training)


class RunLogger:
    """Writes config.json, one progress.csv row and TensorBoard scalars per iteration, validation.csv,
    and one pieces.csv row per start or resume (`piece`)."""

    def __init__(self, out: Path, config: PPOConfig, *, resume: bool, iterations_done: int):
        self.out, self.config = out, config
        (out / "config.json").write_text(json.dumps(asdict(config), indent=2))
        self.tensorboard = _tensorboard(out / "tb")
        self.tensorboard.add_text("config", "\n".join(f"|{k}|{v}|" for k, v in asdict(config).items()))
        self._progress_file, self._progress = _open_csv(out / "progress.csv", CSV_FIELDS, resume, iterations_done)
        self._validation_file, self._validation = _open_csv(out / "validation.csv", VALIDATION_FIELDS, resume, iterations_done)

    def __enter__(self) -> RunLogger:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.tensorboard.close()
        self._progress_file.close()
        self._validation_file.close()

    def iteration(self, stats: dict[str, float]) -> None:
        self._progress.writerow(stats)
        self._progress_file.flush()  # a run read while it trains (vsearch campaign status) sees every finished row
        step = stats["global_step"]
        for key in ("episode_return", "episode_length", "success", "learning_rate"):
            if not math.isnan(stats[key]):  # an iteration in which no episode ended has no episode means
                self.tensorboard.add_scalar(f"charts/{key}", stats[key], step)
        self.tensorboard.add_scalar("charts/SPS", stats["sps"], step)
        for key in ("rollout_sps", "rollout_s", "update_s"):
            self.tensorboard.add_scalar(f"time/{key}", stats[key], step)
        for key in ("value_loss", "policy_loss", "entropy", "approx_kl", "clipfrac", "explained_variance", "minibatch_steps"):
            self.tensorboard.add_scalar(f"losses/{key}", stats[key], step)

    def piece(self, run: RunState, device: torch.device) -> None:
        """Append this piece's row to pieces.csv: where it starts and what it runs on."""
        path = self.out / "pieces.csv"
        with path.open("a", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=PIECE_FIELDS)
            if f.tell() == 0:
                writer.writeheader()
            writer.writerow(piece_row(run, self.config, device))

    def validation(self, run: RunState, row: dict[str, float]) -> None:
        self._validation.writerow({"global_step": run.global_step, "iteration": run.iteration, "wall_s": round(run.wall_s, 2), **row})
        self._validation_file.flush()
        for key, value in row.items():
            self.tensorboard.add_scalar(f"validation/{key}", value, run.global_step)


PIECE_FIELDS = ("started_utc", "iteration", "global_step", "device", "cpu", "cpu_capability", "native_bf16",
                "encoder_runs", "threads", "torch")


def piece_row(run: RunState, config: PPOConfig, device: torch.device) -> dict[str, Any]:
    """What this piece of a run trains on. `encoder_runs` is the arithmetic of the layers that
    `bf16=True` puts under autocast (the Nature CNN; the spatial read CNN): bfloat16 only where
    the hardware has it natively (docs/PERFORMANCE.md measures why)."""
    return {
        "started_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "iteration": run.iteration,
        "global_step": run.global_step,
        "device": str(device),
        "cpu": _cpu_model(),
        "cpu_capability": torch.backends.cpu.get_cpu_capability(),
        "native_bf16": native_bf16(device.type),
        "encoder_runs": "bfloat16" if config.bf16 and bf16_runs(device.type) else "float32",
        "threads": torch.get_num_threads(),
        "torch": torch.__version__,
    }


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _open_csv(path: Path, fields: tuple[str, ...], resume: bool, iterations_done: int):
    if resume:
        _truncate_csv(path, fields, iterations_done)
    f = path.open("a" if resume else "w", newline="")
    writer = csv.DictWriter(f, fieldnames=fields, extrasaction="ignore")
    if f.tell() == 0:
        writer.writeheader()
    return f, writer


def _truncate_csv(path: Path, fields: tuple[str, ...], iteration: int) -> None:
    """Drop rows written after the checkpoint: the resumed run writes them again, identically."""
    if not path.is_file():
        return
    with path.open(newline="") as f:
        rows = [r for r in csv.DictReader(f) if int(r["iteration"]) <= iteration]
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=fields, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(rows)


class _NoTensorBoard:
    """Stands in for SummaryWriter when TensorBoard is not installed: progress.csv has it all."""

    def add_text(self, *_args: Any) -> None: ...

    def add_scalar(self, *_args: Any) -> None: ...

    def close(self) -> None: ...


def _tensorboard(log_dir: Path):
    try:
        from torch.utils.tensorboard import SummaryWriter
    except ImportError:  # an install without vsearch[train]: CSV logs only
        print("vsearch train: TensorBoard is not installed (pip install 'vsearch[train]'); writing progress.csv only",
              file=sys.stderr)
        return _NoTensorBoard()
    return SummaryWriter(str(log_dir))


class StopFlag:
    """Set by SIGTERM/SIGINT; the loop finishes its iteration, checkpoints and returns."""

    def __init__(self) -> None:
        self.raised: int | None = None
        self._old: dict[int, Any] = {}

    def __enter__(self) -> StopFlag:
        if threading.current_thread() is threading.main_thread():  # signals reach the main thread only
            for sig in (signal.SIGTERM, signal.SIGINT):
                self._old[sig] = signal.signal(sig, self._handle)
        return self

    def _handle(self, signum: int, _frame: Any) -> None:
        if self.raised is not None:  # a second press gives up at once
            raise KeyboardInterrupt
        self.raised = signum

    def __exit__(self, *exc: Any) -> None:
        for sig, handler in self._old.items():
            signal.signal(sig, handler)
