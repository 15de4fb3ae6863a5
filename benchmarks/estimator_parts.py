"""Which part of the estimate breaks execution? Ground-truth videos of a sim split, executed with the
estimated trajectory, or with one part of it (position + yaw, or opening) replaced by the recorded one.

Variants are three letters, position / yaw / opening, each N (estimated from the video) or L (the split's
recorded labels): ``NNN`` is the estimator, ``NNL`` the estimate with the recorded opening, ``LLN`` the
recorded pose with the estimated opening. Prints per clip and the success fraction per variant.

    MUJOCO_GL=egl OMP_NUM_THREADS=1 .venv/bin/python benchmarks/estimator_parts.py --clips 10 --tasks pick_place grab_cup
"""

from __future__ import annotations

import argparse
import json


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--split", default="sim-h2r/test")
    parser.add_argument("--clips", type=int, default=10)
    parser.add_argument("--tasks", nargs="+", default=["pick_place", "grab_cup"])
    parser.add_argument("--variants", nargs="+", default=["NNN", "NNL", "LLN"])
    parser.add_argument("--estimator", help="estimator weights (default: the shipped ones)")
    parser.add_argument("--ids", nargs="+", help="these clips instead of the first --clips of --tasks")
    args = parser.parse_args()
    import torch

    from h2r_bench.dataset.layout import load_clips
    from h2r_bench.dataset.loader import PairedClipDataset
    from h2r_bench.policy.estimator import LabelPoses, Trajectory, load_estimator
    from h2r_bench.policy.rollout import follow, make_env
    from h2r_bench.splits import resolve_split

    torch.set_num_threads(1)
    local = resolve_split(args.split)
    ids = args.ids or [r["clip_id"] for r in load_clips(local.root) if r["meta"]["task_name"] in args.tasks][: args.clips]
    ds, est, labels, env = PairedClipDataset(local.root), load_estimator(args.estimator), LabelPoses(local.root), make_env(args.split)
    wins = {v: [] for v in args.variants}
    for cid in ids:
        video = ds.video(cid)
        labels.clip_id = cid
        env.reset(seed=0, options={"split": args.split, "clip_id": cid, "plan": video})
        cams, fovy = env.camera
        pick = {"N": est.estimate(video, cams, fovy), "L": labels.estimate(video)}
        for v in args.variants:
            traj = Trajectory(pick[v[0]].pos, pick[v[1]].yaw, pick[v[1]].quat, pick[v[2]].opening)
            env.reset(seed=0, options={"split": args.split, "clip_id": cid, "plan": video})
            wins[v].append(bool(follow(env, traj)[-1][1]["is_success"]))
        print(cid, {v: wins[v][-1] for v in args.variants}, flush=True)
    print(json.dumps({v: f"{sum(w)}/{len(w)}" for v, w in wins.items()}))


if __name__ == "__main__":
    main()
