"""Time the terrain and camera scene generators: levels per second on this machine.

Run `python benchmarks/scene_generation.py --levels 50`. Pin it to one core for a
one-core number: `OPENBLAS_NUM_THREADS=1 taskset -c 0 python benchmarks/scene_generation.py`.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import cv2
import numpy as np

from vsearch_core.scenes.base import Scene
from vsearch_core.scenes.camera import generate_camera
from vsearch_core.scenes.terrain import generate_terrain

GENERATORS: dict[str, Callable[[int], Scene]] = {"terrain": generate_terrain, "camera": generate_camera}


def time_generator(generate: Callable[[int], Scene], levels: int) -> np.ndarray:
    """Seconds per level for levels 0..levels-1, after one warm-up call (which fills caches)."""
    generate(levels)
    seconds = np.empty(levels)
    for level in range(levels):
        start = time.perf_counter()
        generate(level)
        seconds[level] = time.perf_counter() - start
    return seconds


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--levels", type=int, default=30, help="levels timed per generator")
    parser.add_argument("--cv-threads", type=int, default=None, help="cv2.setNumThreads (default: OpenCV's own)")
    args = parser.parse_args()
    if args.cv_threads is not None:
        cv2.setNumThreads(args.cv_threads)
    print(f"{'generator':10s} {'median ms':>10s} {'p90 ms':>8s} {'levels/s':>9s}")
    for name, generate in GENERATORS.items():
        seconds = time_generator(generate, args.levels)
        print(f"{name:10s} {np.median(seconds) * 1e3:10.1f} {np.percentile(seconds, 90) * 1e3:8.1f} {1 / seconds.mean():9.1f}")


if __name__ == "__main__":
    main()
