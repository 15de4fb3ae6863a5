"""Rendered paired frames per second of the sim generator (both videos, masks included).

    .venv/bin/python benchmarks/bench_sim_render.py [--clips 2] [--camera fixed|egocentric]

Builds the world and the renderer once (not timed), then times whole clips: the robot's physics
run, the hand's trajectory and the four render passes per frame (human RGB + mask, robot RGB +
mask). Prints physics and rendering separately and the paired frames per second overall.
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import h2r_bench.envs  # noqa: E402,F401  (before mujoco: headless GL)
from h2r_bench.envs.paired import ClipRecipe, get_renderer, render_pair, simulate  # noqa: E402
from h2r_bench.envs.scene import get_world  # noqa: E402
from h2r_bench.envs.tasks import TASK_NAMES  # noqa: E402
from h2r_bench.protocol import PROTOCOL  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--clips", type=int, default=4, help="clips to time (tasks cycle)")
    parser.add_argument("--camera", default="fixed", choices=("fixed", "egocentric"))
    args = parser.parse_args()

    t0 = time.perf_counter()
    get_world()
    get_renderer()
    print(f"world + renderer set-up: {time.perf_counter() - t0:.2f} s (once per process)")
    sim_s = render_s = 0.0
    for i in range(args.clips):
        recipe = ClipRecipe(TASK_NAMES[i % len(TASK_NAMES)], "K00", "S0", args.camera, seed=i)
        t = time.perf_counter()
        sim = simulate(recipe)
        sim_s += time.perf_counter() - t
        t = time.perf_counter()
        render_pair(sim)
        render_s += time.perf_counter() - t
    frames = args.clips * PROTOCOL.num_frames
    print(f"{args.clips} clips x {PROTOCOL.num_frames} frames, camera={args.camera}, cpus={os.cpu_count()}")
    print(f"physics: {sim_s / args.clips:.2f} s/clip; rendering (2 videos + 2 masks): {render_s / args.clips:.2f} s/clip")
    print(f"paired frames/s: {frames / (sim_s + render_s):.1f} overall, {frames / render_s:.1f} rendering only")


if __name__ == "__main__":
    main()
