"""Who plays what, in which order: per-participant orders drawn from a stored seed."""

from __future__ import annotations

import secrets
from dataclasses import dataclass

import numpy as np

from .protocol import Protocol

CODE_ALPHABET = "ABCDEFGHJKLMNPQRSTUVWXYZ23456789"  # no 0/O, 1/I look-alikes


@dataclass(frozen=True)
class Assignment:
    """The levels one participant plays, in order. Never sent to the participant."""

    practice: list[int]
    trials: list[int]


def new_order_seed() -> int:
    return secrets.randbits(62)


def assign(protocol: Protocol, order_seed: int) -> Assignment:
    """The practice and trial order for `order_seed`; the same seed always gives the same order."""
    rng = np.random.default_rng(np.random.SeedSequence([int(order_seed), 0x5EA4C4]))
    practice = list(protocol.practice_levels)
    trials = list(protocol.trial_levels)
    if protocol.randomise_practice:
        practice = [practice[i] for i in rng.permutation(len(practice))]
    if protocol.randomise_trials:
        trials = [trials[i] for i in rng.permutation(len(trials))]
    return Assignment(practice=practice, trials=trials)


def random_code() -> str:
    return "".join(secrets.choice(CODE_ALPHABET) for _ in range(10))


def completion_code(protocol: Protocol) -> str:
    """The protocol's fixed code (as panels expect), or a fresh random one."""
    return protocol.completion_code or random_code()


def redirect_for(protocol: Protocol, code: str) -> str | None:
    if not protocol.redirect_url:
        return None
    return protocol.redirect_url.replace("{code}", code)
