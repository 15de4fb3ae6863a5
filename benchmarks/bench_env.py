"""H2R-Kitchen-v0 throughput: env steps per second, and seconds per executed clip (estimator + env).

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/bench_env.py [--split sim-h2r/tiny] [--clips 4]

Makes the env once (world compile and GL context, not timed), then for each clip of the split times
``reset`` (dress the scene, decode the plan), 40 ``step`` calls with the clip's recorded actions
(physics at 480 Hz, IK, one robot render per step) and, separately, the whole ``execute_clip``
(the keypoint estimator reads the reference video, the Panda follows it). Prints the means; numbers on a shared
machine are only comparable as ratios within one run.
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402


def main() -> None:
    import gymnasium

    import h2r_bench  # noqa: F401
    from h2r_bench.dataset.loader import PairedClipDataset
    from h2r_bench.envs.kitchen_env import normalize_action
    from h2r_bench.policy.estimator import load_estimator
    from h2r_bench.policy.rollout import execute_clip
    from h2r_bench.splits import resolve_split

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--split", default="sim-h2r/tiny")
    parser.add_argument("--clips", type=int, default=4)
    args = parser.parse_args()
    split = resolve_split(args.split)
    ds = PairedClipDataset(split.root, with_labels=True)
    t0 = time.perf_counter()
    env = gymnasium.make("H2R-Kitchen-v0", split=str(split.root)).unwrapped
    env.reset(seed=0)
    estimator = load_estimator()
    print(f"make + first reset + estimator load: {time.perf_counter() - t0:.2f} s (once per process)")
    reset_s, step_s, steps, exec_s, ok = [], 0.0, 0, [], []
    for cid in ds.clip_ids[: args.clips]:
        clip = ds.clip(cid)
        t = time.perf_counter()
        env.reset(seed=0, options={"clip_id": cid})
        reset_s.append(time.perf_counter() - t)
        t = time.perf_counter()
        for a in normalize_action(clip.action[1:]):
            env.step(a)
            steps += 1
        step_s += time.perf_counter() - t
        t = time.perf_counter()
        row = execute_clip(env, estimator, str(split.root), cid, clip.robot)
        exec_s.append(time.perf_counter() - t)
        ok.append(row["success"])
    env.close()
    print(f"{len(reset_s)} clips of {split.name}")
    print(f"reset: {np.mean(reset_s):.2f} s/clip")
    print(f"step: {steps / step_s:.1f} steps/s ({1000 * step_s / steps:.1f} ms/step; physics + IK + one 416x224 render)")
    print(f"executed clip (estimator on 41 frames + reset + 40 steps): {np.mean(exec_s):.2f} s/clip; "
          f"successes {sum(ok)}/{len(ok)}")


if __name__ == "__main__":
    main()
