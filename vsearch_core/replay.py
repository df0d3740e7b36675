"""A replay is data: env, level, version, actions, path and found events (viser habit).

One JSON-able shape shared by the server, the web UI, the viser viewer and the figures.
"""

from __future__ import annotations

import io
import json
from dataclasses import asdict, dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np

from . import __version__
from .envs.specs import make_spec
from .metrics import episode_success, shortest_search_length, spl_term

FORMAT = "vsearch-replay/1"


@dataclass
class Replay:
    """The one episode record: what evaluation plays, the server stores and the viewers show."""

    env: str
    grid: tuple[int, int]
    level: int
    player: str  # "agent" or "human"
    agent: str  # baseline/policy name, or the participant's opaque id
    actions: list[int]
    positions: list[tuple[int, int]]  # start first; len(actions) + 1 entries
    found_steps: list[int]  # 1-based step of each found target
    target_cells: list[tuple[int, int]]
    seed: int | None = None
    timestamps: list[float] | None = None  # seconds since the episode start, one per action
    rewards: list[float] | None = None  # one per action, where the player's rewards were logged
    version: str = __version__
    memory: np.ndarray | None = field(default=None, repr=False)  # [steps+1, C, H, W]

    @property
    def steps(self) -> int:
        return len(self.actions)

    @property
    def success(self) -> bool:
        return episode_success(len(self.found_steps), len(self.target_cells))

    @cached_property
    def shortest(self) -> int:
        spec = make_spec(self.env, tuple(self.grid))
        return shortest_search_length(self.positions[0], self.target_cells, spec.grid, spec.wrap_cols)

    @property
    def spl(self) -> float:
        return spl_term(self.success, self.steps, self.shortest)

    def metrics(self) -> dict:
        return {"steps": self.steps, "success": self.success, "shortest": self.shortest, "spl": self.spl,
                "found": len(self.found_steps)}

    def to_dict(self) -> dict:
        d = asdict(self)
        d.pop("memory")
        d["format"] = FORMAT
        d["grid"] = list(self.grid)
        d["positions"] = [list(p) for p in self.positions]
        d["target_cells"] = [list(c) for c in self.target_cells]
        d["metrics"] = self.metrics()
        d["has_memory"] = self.memory is not None
        return d

    @classmethod
    def from_dict(cls, d: dict, memory: np.ndarray | None = None) -> Replay:
        if d.get("format", FORMAT) != FORMAT:
            raise ValueError(f"unsupported replay format {d.get('format')!r}; expected {FORMAT}")
        return cls(
            env=d["env"],
            grid=tuple(d["grid"]),
            level=int(d["level"]),
            player=d["player"],
            agent=d["agent"],
            actions=[int(a) for a in d["actions"]],
            positions=[tuple(int(v) for v in p) for p in d["positions"]],
            found_steps=[int(s) for s in d["found_steps"]],
            target_cells=[tuple(int(v) for v in c) for c in d["target_cells"]],
            seed=d.get("seed"),
            timestamps=d.get("timestamps"),
            rewards=d.get("rewards"),
            version=d.get("version", __version__),
            memory=memory,
        )

    # ---- files ------------------------------------------------------------------------
    def save(self, path: str | Path) -> None:
        """A `.json` replay; the memory maps, if any, go beside it as `<name>.memory.npz`."""
        path = Path(path)
        path.write_text(json.dumps(self.to_dict()))
        if self.memory is not None:
            path.with_suffix(".memory.npz").write_bytes(memory_to_bytes(self.memory))

    @classmethod
    def load(cls, path: str | Path) -> Replay:
        path = Path(path)
        try:
            d = json.loads(path.read_text())
        except (OSError, json.JSONDecodeError) as err:
            raise ValueError(f"cannot read replay {path}: {err}") from None
        mem_path = path.with_suffix(".memory.npz")
        memory = memory_from_bytes(mem_path.read_bytes()) if mem_path.exists() else None
        return cls.from_dict(d, memory)


def memory_to_bytes(memory: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.savez_compressed(buf, memory=memory.astype(np.float16))
    return buf.getvalue()


def memory_from_bytes(blob: bytes) -> np.ndarray:
    with np.load(io.BytesIO(blob)) as f:
        return f["memory"].astype(np.float32)
