"""Export a terrain replay as a static recording for offline viewing or embedding.

Writes `terrain.viser` (viser's recording format: the scene plus one frame per
step) and `terrain.html`, a self-contained page with the recording inside that any
browser opens without a server. The GUI panels are not part of a recording; the
3D scene, the path and the reveal at the end are.

    python webui/viewer/examples/03_export_recording.py --out-dir /tmp
"""

from __future__ import annotations

import argparse
from pathlib import Path

import viser

from vsearch_core.envs.specs import TEST_LEVEL_START
from webui.viewer.app import ReplayViewer
from webui.viewer.cli import play_live


def main(out_dir: Path = Path("."), level: int = TEST_LEVEL_START, fps: float = 8.0) -> None:
    replay = play_live("terrain", None, level, "exhaustive", seed=0)
    server = viser.ViserServer(host="127.0.0.1", port=8080, verbose=False)
    viewer = ReplayViewer(server, replay, autoplay=False)
    try:
        for name in ("terrain.viser", "terrain.html"):
            size = viewer.export(out_dir / name, fps=fps)
            print(f"wrote {out_dir / name} ({size / 1e6:.1f} MB)")
    finally:
        viewer.close()
        server.stop()


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out-dir", type=Path, default=Path("."))
    parser.add_argument("--level", type=int, default=TEST_LEVEL_START)
    parser.add_argument("--fps", type=float, default=8.0)
    main(**vars(parser.parse_args()))
