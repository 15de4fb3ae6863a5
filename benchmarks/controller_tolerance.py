"""How precise must a video's trajectory be? The recorded trajectories of a sim split, executed shifted by fixed
offsets (metres, world x y z), success per offset and task: the error budget a pose estimator has to meet.

    MUJOCO_GL=egl OMP_NUM_THREADS=1 .venv/bin/python benchmarks/controller_tolerance.py --tasks pull_plate --clips 4
"""

from __future__ import annotations

import argparse
import json

DEFAULT_OFFSETS = ["0,0,0", "0,0,0.003", "0,0,0.005", "0,0,0.008", "0,0,-0.005", "0,0.01,0", "0.01,0,0"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--split", default="sim-h2r/test")
    parser.add_argument("--tasks", nargs="+", default=["pick_place", "grab_cup", "push_box", "pull_plate"])
    parser.add_argument("--clips", type=int, default=4, help="clips per task")
    parser.add_argument("--offsets", nargs="+", default=DEFAULT_OFFSETS, help="x,y,z in metres")
    args = parser.parse_args()
    import numpy as np

    from h2r_bench.dataset.layout import load_clips
    from h2r_bench.dataset.loader import PairedClipDataset
    from h2r_bench.policy.estimator import LabelPoses, Trajectory
    from h2r_bench.policy.rollout import follow, make_env
    from h2r_bench.splits import resolve_split

    local = resolve_split(args.split)
    rows = load_clips(local.root)
    ds, labels, env = PairedClipDataset(local.root), LabelPoses(local.root), make_env(args.split)
    offsets = [np.array([float(v) for v in o.split(",")]) for o in args.offsets]
    table = {}
    for task in args.tasks:
        wins = np.zeros(len(offsets), dtype=int)
        ids = [r["clip_id"] for r in rows if r["meta"]["task_name"] == task][: args.clips]
        for cid in ids:
            video = ds.video(cid)
            labels.clip_id = cid
            recorded = labels.estimate(video)
            for j, off in enumerate(offsets):
                shifted = Trajectory(recorded.pos + off, recorded.yaw, recorded.quat, recorded.opening)
                env.reset(seed=0, options={"split": args.split, "clip_id": cid, "plan": video})
                wins[j] += bool(follow(env, shifted)[-1][1]["is_success"])
        table[task] = {o: f"{w}/{len(ids)}" for o, w in zip(args.offsets, wins)}
        print(task, json.dumps(table[task]), flush=True)


if __name__ == "__main__":
    main()
