"""How smoothly a robot's gripper moves in a video: the tolerance behind exec SR's "the video shows a robot's motion".

A rollout counts for exec SR and exec progress only where the read grip-site path's 90th-percentile acceleration
(``h2r_bench.policy.rollout.path_acceleration``) is within ``h2r_bench.policy.execute.FOLLOW_TOLERANCE_M``. This
script measures it, and the Panda's lag behind the video, on the **ground-truth videos of the train splits**
(scripted robot motions, as fast as the sim data's robot moves; never a test split), so the tolerance is set from
robot videos, not from the broken videos it must reject.

    MUJOCO_GL=egl OMP_NUM_THREADS=1 .venv/bin/python benchmarks/follow_tolerance.py --clips 40
    .venv/bin/python benchmarks/follow_tolerance.py --split sim-h2r/tiny --clips 4           # smoke
"""

from __future__ import annotations

import argparse
import sys

import numpy as np


def lags(split: str, clips: int) -> list[tuple[str, bool, float, float]]:
    """(clip id, success, 90th-percentile lag, 90th-percentile path acceleration; m) of the ground-truth videos of
    the first ``clips`` clips."""
    from h2r_bench.dataset.loader import PairedClipDataset
    from h2r_bench.policy.execute import prepare
    from h2r_bench.policy.rollout import execute_clip, make_env
    from h2r_bench.policy.reading import TrajectoryCache, default_cache_dir

    local, _, estimator = prepare(split)
    cache = TrajectoryCache(default_cache_dir(), estimator)
    dataset = PairedClipDataset(local.root)
    env = make_env(str(local.root))
    out = []
    try:
        for cid in local.clip_ids[:clips]:
            row = execute_clip(env, estimator, str(local.root), cid, dataset.video(cid), cache)
            out.append((cid, row["success"], row["lag_p90_m"], row["accel_p90_m"]))
    finally:
        env.close()
    return out


def main() -> int:
    from h2r_bench.policy.execute import FOLLOW_TOLERANCE_M

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--split", action="append", help="a sim split (default: sim-h2r/train and sim-epic/train)")
    parser.add_argument("--clips", type=int, default=40, help="the first N clips of each split")
    args = parser.parse_args()
    for split in args.split or ("sim-h2r/train", "sim-epic/train"):
        rows = lags(split, args.clips)
        lag, accel = (np.array([r[k] for r in rows]) * 100 for k in (2, 3))
        print(f"{split}: {len(rows)} ground-truth videos; path acceleration p90 per clip (cm / frame^2): median "
              f"{np.median(accel):.2f}, 95th percentile {np.percentile(accel, 95):.2f}, max {accel.max():.2f}, over "
              f"the tolerance {100 * FOLLOW_TOLERANCE_M:.1f}: {int((accel > 100 * FOLLOW_TOLERANCE_M).sum())}; the "
              f"Panda's lag p90 (cm): median {np.median(lag):.2f}, max {lag.max():.2f} (a robot the scene blocks lags "
              "without its video being at fault)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
