"""The browser pages (plain HTML/JS/CSS, no build step) that the server serves.

`PAGES_DIR` holds one HTML file per page; `STATIC_DIR` holds the scripts and the
stylesheet, served under `/static/`. The viser viewer lives in `webui.viewer`.
"""

from __future__ import annotations

from pathlib import Path

PAGES_DIR = Path(__file__).resolve().parent / "pages"
STATIC_DIR = Path(__file__).resolve().parent / "static"
PAGES = ("home", "play", "replay", "results")


def page_path(name: str) -> Path:
    """The HTML file of a page by name (`home`, `play`, `replay`, `results`)."""
    if name not in PAGES:
        raise KeyError(f"unknown page {name!r}; choose one of: {', '.join(PAGES)}")
    return PAGES_DIR / f"{name}.html"
