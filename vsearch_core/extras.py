"""Optional dependencies: the parts of vsearch that only some users need live in extras.

`pip install vsearch` serves the app, plays and evaluates agents. Training logs and
figures need `vsearch[train]` (TensorBoard, matplotlib), sweeps on Ray need
`vsearch[sweeps]`. A missing extra gives one line that names the install command.
"""

from __future__ import annotations

import importlib
from types import ModuleType

from .envs.specs import SpecError


class MissingExtra(SpecError):
    """An optional dependency is not installed; the message names the extra that brings it."""


def require(module: str, extra: str, purpose: str) -> ModuleType:
    try:
        return importlib.import_module(module)
    except ImportError:
        raise MissingExtra(f"{purpose} needs {module.split('.')[0]}: pip install 'vsearch[{extra}]'") from None


def pyplot():
    """matplotlib's pyplot on the file-only Agg backend (no display on servers)."""
    matplotlib = require("matplotlib", "train", "drawing figures")
    matplotlib.use("Agg")
    return importlib.import_module("matplotlib.pyplot")
