"""Human-baseline studies: protocols (TOML data files), assignment, analysis and export.

Imports vsearch_core only; the server stores and serves what these functions compute.
"""

from pathlib import Path

PROTOCOLS_DIR = Path(__file__).parent / "protocols"
