"""The scripted searchers of thesis Algorithms 2–5, vectorised over the engine's batch.

Each has the oracle detector: it INDICATEs by itself whenever an unfound target is in
the current cell. That is the one secret they are granted (`uses_oracle_detector`); like
every other player they see a `SearcherView` and act through `SearchEngine.step`.
"""

from __future__ import annotations

import numpy as np

from .engine import Action, SearcherView
from .envs.specs import SpecError

# the thesis's fixed order for the exhaustive sweep: UP, RIGHT, DOWN, LEFT
EXHAUSTIVE_ORDER = np.array([Action.UP, Action.RIGHT, Action.DOWN, Action.LEFT])


class Baseline:
    """Shared skeleton: oracle INDICATE, otherwise `choose_move` (docs/RULES.md §3)."""

    name = "baseline"
    envs: tuple[str, ...] | None = None  # None: works on every env
    uses_oracle_detector = True  # the thesis's baselines know when a target is in the cell

    def __init__(self, seed: int | None = None):
        self.rng = np.random.default_rng(seed)

    def reset(self, searcher: SearcherView, seed: int | None = None) -> None:
        if self.envs is not None and searcher.spec.name not in self.envs:
            raise SpecError(f"the {self.name} baseline only works on: {', '.join(self.envs)}")
        if seed is not None:
            self.rng = np.random.default_rng(seed)

    def act(self, searcher: SearcherView, image: np.ndarray, position: np.ndarray, episode_start: np.ndarray) -> np.ndarray:
        moves = self.choose_move(searcher, image)
        return np.where(searcher.target_here(), int(Action.INDICATE), moves).astype(np.int64)

    def choose_move(self, searcher: SearcherView, image: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    # helpers -------------------------------------------------------------------------
    def _random_moves(self, n: int) -> np.ndarray:
        return self.rng.integers(0, 4, size=n)

    @staticmethod
    def _unvisited(searcher: SearcherView) -> np.ndarray:
        """bool [B, 4]: the move action reaches a cell never visited (a blocked move never does)."""
        nb = searcher.neighbours()
        rows = np.arange(searcher.num_envs)[:, None]
        return ~searcher.visited[rows, nb[..., 0], nb[..., 1]]

    def _best_unvisited(self, searcher: SearcherView, score: np.ndarray) -> np.ndarray:
        """The unvisited move with the highest score, or a random move if none is unvisited."""
        unvisited = self._unvisited(searcher)
        score = np.where(unvisited, score, -np.inf)
        pick = np.argmax(score, axis=1)
        return np.where(unvisited.any(axis=1), pick, self._random_moves(searcher.num_envs))


class RandomBaseline(Baseline):
    """Algorithm 2: a uniform random move."""

    name = "random"

    def choose_move(self, searcher, image):
        return self._random_moves(searcher.num_envs)


class GreedyBaseline(Baseline):
    """Algorithm 3: a uniform choice among the moves that reach an unvisited cell."""

    name = "greedy"

    def choose_move(self, searcher, image):
        return self._best_unvisited(searcher, self.rng.random((searcher.num_envs, 4)))


class ExhaustiveBaseline(Baseline):
    """Algorithm 4: the first unvisited move in the order UP, RIGHT, DOWN, LEFT."""

    name = "exhaustive"
    _RANK = np.empty(4)
    _RANK[EXHAUSTIVE_ORDER] = -np.arange(4)  # earlier in the order scores higher

    def choose_move(self, searcher, image):
        return self._best_unvisited(searcher, np.broadcast_to(self._RANK, (searcher.num_envs, 4)))


def view_density_gradient(image: np.ndarray) -> np.ndarray:
    """Mean (d/drow, d/dcol) of the blue-spot density t over each view, float [B, 2].

    t is read back from the pixels (R = G = 255·(1−t)); red target pixels carry no
    density information and are replaced by the view's mean before differencing.
    """
    img = image.astype(np.float32)
    t = 1.0 - img[..., 1] / 255.0
    target = img[..., 2] < 128
    if target.any():
        mean = np.where(target, 0.0, t).sum(axis=(1, 2)) / np.maximum((~target).sum(axis=(1, 2)), 1)
        t = np.where(target, mean[:, None, None], t)
    # central differences averaged over the view equal the mean of a (smoothed) Sobel response
    d_row = (t[:, 2:, :] - t[:, :-2, :]).mean(axis=(1, 2)) / 2.0
    d_col = (t[:, :, 2:] - t[:, :, :-2]).mean(axis=(1, 2)) / 2.0
    return np.stack([d_row, d_col], axis=1)


class HandcraftedBaseline(Baseline):
    """Algorithm 5 (gaussian only): the unvisited move towards the bluest direction."""

    name = "handcrafted"
    envs = ("gaussian",)

    def choose_move(self, searcher, image):
        g = view_density_gradient(image)
        # directional derivative of t along UP, DOWN, LEFT, RIGHT
        score = np.stack([-g[:, 0], g[:, 0], -g[:, 1], g[:, 1]], axis=1)
        # flat (white) views quantise to a zero gradient: break ties in the exhaustive
        # sweep order, so the baseline sweeps instead of always trying UP first
        return self._best_unvisited(searcher, score + 1e-9 * ExhaustiveBaseline._RANK)


BASELINES: dict[str, type[Baseline]] = {
    cls.name: cls for cls in (RandomBaseline, GreedyBaseline, ExhaustiveBaseline, HandcraftedBaseline)
}


def make_baseline(name: str, seed: int | None = None) -> Baseline:
    try:
        return BASELINES[name](seed)
    except KeyError:
        raise SpecError(f"unknown baseline {name!r}; choose one of: {', '.join(BASELINES)}") from None
