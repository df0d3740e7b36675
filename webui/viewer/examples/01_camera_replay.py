"""Camera replay: the exhaustive baseline sweeping a held-out camera level, in 3D.

Shows the island as a textured height-field mesh, the pan-tilt camera at its centre
as a frustum carrying its current 64×64 view, and the path as a time-coloured trail
of view directions. Press Play (it starts by itself when the page opens); the red
cubes appear at the end. Same as `vsearch view --env camera --level 1000000000
--agent exhaustive`.

    python webui/viewer/examples/01_camera_replay.py --level 1000000003
"""

from __future__ import annotations

import argparse

import viser

from vsearch_core.envs.specs import TEST_LEVEL_START
from webui.viewer.app import ReplayViewer, serve_until_interrupted
from webui.viewer.cli import play_live


def main(level: int = TEST_LEVEL_START, agent: str = "exhaustive", port: int = 8080) -> None:
    replay = play_live("camera", None, level, agent, seed=0)
    server = viser.ViserServer(host="127.0.0.1", port=port)
    viewer = ReplayViewer(server, replay)
    print(f"{replay.steps} steps, success {replay.success}; open http://127.0.0.1:{server.get_port()}")
    serve_until_interrupted(server, viewer)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--level", type=int, default=TEST_LEVEL_START)
    parser.add_argument("--agent", default="exhaustive")
    parser.add_argument("--port", type=int, default=8080)
    main(**vars(parser.parse_args()))
