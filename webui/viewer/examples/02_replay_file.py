"""A replay is data: save a gaussian episode to JSON, load it back, and view the file.

The greedy baseline plays one held-out level; the episode is written with
`Replay.save` (the same file `vsearch view --replay-file` opens) and read back with
`Replay.load`, then shown on the image plane with its time-coloured path. Tick
"Reveal targets" to see the three red targets before the end.

    python webui/viewer/examples/02_replay_file.py --path /tmp/gaussian.json
"""

from __future__ import annotations

import argparse
from pathlib import Path

import viser

from vsearch_core.envs.specs import TEST_LEVEL_START
from vsearch_core.replay import Replay
from webui.viewer.app import ReplayViewer, serve_until_interrupted
from webui.viewer.cli import play_live


def main(path: Path = Path("gaussian_replay.json"), level: int = TEST_LEVEL_START, port: int = 8080) -> None:
    play_live("gaussian", None, level, "greedy", seed=0).save(path)
    replay = Replay.load(path)
    print(f"wrote and read {path}: {replay.steps} steps, found {len(replay.found_steps)}")
    server = viser.ViserServer(host="127.0.0.1", port=port)
    viewer = ReplayViewer(server, replay)
    serve_until_interrupted(server, viewer)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--path", type=Path, default=Path("gaussian_replay.json"))
    parser.add_argument("--level", type=int, default=TEST_LEVEL_START)
    parser.add_argument("--port", type=int, default=8080)
    main(**vars(parser.parse_args()))
