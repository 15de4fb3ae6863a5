"""How far one rollout moves when the pose read moves by a last-bit amount: the size of the difference that another
machine's floating point makes to exec SR and exec progress (why ``leaderboard verify`` replaces a submission's exec
numbers with its own execution instead of refusing a difference).

Each clip's predicted video is executed three times in H2R-Kitchen-v0: as read, and with the read grip path moved by
+1e-12 m and -1e-12 m; printed per clip: progress, success, mean pose error; then how many clips moved.

    MUJOCO_GL=egl OMP_NUM_THREADS=1 .venv/bin/python scripts/exec_sensitivity.py --split sim-h2r/test --clips 24 \\
        --pred runs/board/copy-human__sim-h2r__test__h2r/predictions
"""

from __future__ import annotations

import argparse
import dataclasses
import sys

import numpy as np

EPS_M = 1e-12


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--split", default="sim-h2r/test")
    parser.add_argument("--clips", type=int, default=24, help="the first N clips")
    parser.add_argument("--pred", help="a predictions folder (default: the reference robot videos)")
    args = parser.parse_args()

    import h2r_bench.policy.reading as reading
    from h2r_bench.dataset.loader import PairedClipDataset
    from h2r_bench.policy import rollout
    from h2r_bench.policy.execute import prepare
    from h2r_bench.policy.reading import TrajectoryCache, default_cache_dir
    from h2r_bench.predictions import load_prediction

    local, _, estimator = prepare(args.split)
    cache = TrajectoryCache(default_cache_dir(), estimator)
    dataset = PairedClipDataset(local.root)
    read = reading.read_trajectory
    env = rollout.make_env(args.split)
    moved, flips = [], 0
    try:
        for cid in local.clip_ids[:args.clips]:
            video = dataset.video(cid) if args.pred is None else load_prediction(args.pred, cid)
            rows = []
            for eps in (0.0, EPS_M, -EPS_M):
                def moved_read(*a, eps=eps, **k):
                    traj = read(*a, **k)
                    return dataclasses.replace(traj, pos=traj.pos + eps)

                reading.read_trajectory = moved_read
                rows.append(rollout.execute_clip(env, estimator, args.split, cid, video, cache))
            progress = [r["progress"] for r in rows]
            moved.append(max(abs(p - progress[0]) for p in progress))
            flips += len({r["success"] for r in rows}) > 1
            errors = " / ".join(f"{r['pose_error_m']:.12f}" for r in rows)
            print(f"{cid} {rows[0]['task']:<10} progress {' / '.join(f'{p:.6f}' for p in progress)}  success "
                  f"{[r['success'] for r in rows]}  pose error {errors}")
    finally:
        reading.read_trajectory = read
    moved = np.array(moved)
    print(f"{args.split}: {len(moved)} clips; exec progress moved by more than 1e-6 on {(moved > 1e-6).sum()}, by more "
          f"than 1e-3 on {(moved > 1e-3).sum()} (largest {moved.max():.3g}); success flipped on {flips}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
