"""vsearch core: search environments, the batched engine, baselines, metrics and agents.

The core knows nothing of the web server, the database or the browser UI.
"""

__version__ = "0.1.0"

from . import envs  # noqa: E402,F401  (registers the gymnasium ids)
