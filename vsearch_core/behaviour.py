"""How a player searched, read off its episode records (docs/RULES.md §4.4).

Length and SPL say how long a search took; these say where the steps went: moves back
into cells already seen, moves off the grid, targets walked past, presses that found
nothing. They take any `Replay`, so agents, baselines and people are read the same way.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass

from .engine import Action
from .replay import Replay


@dataclass(frozen=True)
class PathCounts:
    """Counts over one episode's actions. `moves` are the movement actions, `blocked` those
    that left the player in place (off the grid's edge); every other move enters a cell, a
    revisit when that cell was occupied earlier in the episode (the start cell included)."""

    moves: int
    blocked: int
    revisits: int
    cells_visited: int
    presses: int
    wasted_presses: int  # INDICATE presses that found no target


def count_path(start: tuple[int, int] | None, actions: Sequence[int], cells: Sequence[tuple[int, int]],
               found: Sequence[bool]) -> PathCounts:
    """`cells[t]` is the cell after action t and `found[t]` whether it found a target. The
    study export calls this on logged key presses, evaluation on replays; a missing `start`
    (an export without it) only means the first move cannot be told blocked."""
    seen = {start} if start is not None else set()
    here = start
    moves = blocked = revisits = presses = wasted = 0
    for action, there, hit in zip(actions, cells, found, strict=True):
        if action == Action.INDICATE:
            presses += 1
            wasted += not hit
        else:
            moves += 1
            if there == here:
                blocked += 1
            elif there in seen:
                revisits += 1
            seen.add(there)
        here = there
    return PathCounts(moves, blocked, revisits, len(seen), presses, wasted)


@dataclass(frozen=True)
class EpisodeBehaviour(PathCounts):
    steps: int
    target_cells: int
    passed_over: int  # target cells the player left without having found them there


def count_passed_over(positions: Sequence[tuple[int, int]], target_cells: Iterable[tuple[int, int]],
                      found_steps: Iterable[int]) -> int:
    """Distinct target cells the player left while they were still unfound. `positions` has
    the start cell first, then the cell after each action; `found_steps` are the 1-based steps
    that found a target (an INDICATE does not move, so it found the cell it was pressed on)."""
    found_at: dict[tuple[int, int], int] = {}  # target cell -> index of the press that found it
    for s in sorted(found_steps):
        found_at.setdefault(tuple(positions[s - 1]), s - 1)
    steps = len(positions) - 1
    return sum(
        any(positions[t] == cell and positions[t + 1] != cell for t in range(found_at.get(cell, steps)))
        for cell in {tuple(c) for c in target_cells}
    )


def episode_behaviour(replay: Replay) -> EpisodeBehaviour:
    positions = [tuple(p) for p in replay.positions]
    found_steps = set(replay.found_steps)
    found = [t + 1 in found_steps for t in range(replay.steps)]
    counts = count_path(positions[0], replay.actions, positions[1:], found)
    return EpisodeBehaviour(
        **asdict(counts), steps=replay.steps, target_cells=len({tuple(c) for c in replay.target_cells}),
        passed_over=count_passed_over(positions, replay.target_cells, found_steps),
    )


def _share(part: int, whole: int) -> float | None:
    return part / whole if whole else None


def search_behaviour(replays: Iterable[Replay]) -> dict[str, float | int | None]:
    """Pooled over the episodes: each share is a ratio of sums, so long episodes weigh by their steps.

    - `revisit_share`: moves into a cell visited before, of the moves that changed cell;
    - `blocked_share`: moves that hit the grid's edge, of all moves;
    - `cells_visited`: distinct cells per episode (start cell included), and `coverage` the
      same as a fraction of the grid;
    - `passed_over_share`: target cells left unfound, of all target cells, and
      `episodes_passing_over` the fraction of episodes with at least one;
    - `wasted_press_share`: INDICATE presses that found nothing, of all presses.
    """
    replays = list(replays)
    if not replays:
        return {"episodes": 0}
    eps = [episode_behaviour(r) for r in replays]
    h, w = replays[0].grid
    total = {f: sum(getattr(e, f) for e in eps) for f in EpisodeBehaviour.__dataclass_fields__}
    entering = total["moves"] - total["blocked"]
    return {
        "episodes": len(eps),
        "mean_steps": total["steps"] / len(eps),
        "revisit_share": _share(total["revisits"], entering),
        "blocked_share": _share(total["blocked"], total["moves"]),
        "cells_visited": total["cells_visited"] / len(eps),
        "coverage": total["cells_visited"] / (len(eps) * h * w),
        "passed_over_share": _share(total["passed_over"], total["target_cells"]),
        "episodes_passing_over": sum(e.passed_over > 0 for e in eps) / len(eps),
        "wasted_press_share": _share(total["wasted_presses"], total["presses"]),
    }
