"""How closely the Panda follows a video it can follow: the tolerance behind exec SR's "the Panda followed the video".

A rollout counts for exec SR and exec progress only where the Panda followed the video: the 90th percentile over
the 40 steps of the distance between the grip site it reached and the one read from the video stays within
``h2r_bench.policy.execute.FOLLOW_TOLERANCE_M``. This script measures that lag on the **ground-truth videos of the
train splits** (scripted robot motions, as fast as the sim data's robot moves; never a test split), so the
tolerance is set from videos a Panda can follow, not from the broken videos it must reject.

    MUJOCO_GL=egl OMP_NUM_THREADS=1 .venv/bin/python benchmarks/follow_tolerance.py --clips 40
    .venv/bin/python benchmarks/follow_tolerance.py --split sim-h2r/tiny --clips 4           # smoke
"""

from __future__ import annotations

import argparse
import sys

import numpy as np


def lags(split: str, clips: int) -> list[tuple[str, bool, float]]:
    """(clip id, success, 90th-percentile lag in m) of the ground-truth video of the first ``clips`` clips."""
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
            out.append((cid, row["success"], row["lag_p90_m"]))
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
        lag = np.array([r[2] for r in rows]) * 100
        print(f"{split}: {len(rows)} ground-truth videos, lag p90 per clip (cm): median {np.median(lag):.2f}, "
              f"95th percentile {np.percentile(lag, 95):.2f}, max {lag.max():.2f}; over the tolerance "
              f"{100 * FOLLOW_TOLERANCE_M:.1f} cm: {int((lag > 100 * FOLLOW_TOLERANCE_M).sum())}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
