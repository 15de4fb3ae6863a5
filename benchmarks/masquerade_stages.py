"""Which stage of Masquerade keeps its robot videos from executing? Per clip of a sim split, the pipeline's own
numbers beside the recorded robot trajectory, and three executions that isolate the stages.

For each clip the pipeline runs (default ``masquerade-gt-pose``: ground-truth hand keypoints and masks, so the
hand stage is exact) and is compared, frame by frame, with what the sim recorded for the robot:

* retarget: the grip-site targets (before any rendering) against the recorded grip site, during contact
  (the recorded gripper closed) and overall; the targets' yaw against the recorded yaw; the targets'
  open/closed state against the recorded one, and the frame the target first closes against the recorded one;
* track: the rendered Panda's grip site (the pipeline's own tracking) against its targets;
* estimator: the shipped pose estimator's read of the composited video against the tracked grip site;
* execution, three ways in H2R-Kitchen-v0: the **targets** themselves (no rendering, no estimator), the
  **tracked** trajectory (what the rendered arm did), the **estimator's read** of the video (exec SR's way).

A failing clip is named by the first stage whose execution fails: ``retarget`` (the targets themselves fail;
sub-cause: offset, yaw, grasp timing/opening, from the numbers above), ``track`` (targets succeed, the tracked
trajectory does not), ``estimator`` (the tracked one succeeds, the read one does not).

    MUJOCO_GL=egl OMP_NUM_THREADS=1 .venv/bin/python benchmarks/masquerade_stages.py --split sim-h2r/test --json out.json
    .venv/bin/python benchmarks/masquerade_stages.py --split sim-h2r/tiny --model masquerade      # estimated hands
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

CLOSE = 0.07  # m: the estimator's open/closed threshold


def _yaw(mats: np.ndarray) -> np.ndarray:
    from h2r_bench.policy.kinematics import grip_yaw

    return np.unwrap(2 * np.array([grip_yaw(m) for m in mats])) / 2


def _wrap(a: np.ndarray) -> np.ndarray:  # a parallel gripper repeats every half turn
    return (a + np.pi / 2) % np.pi - np.pi / 2


def trajectory(pos, mats, opening):
    from h2r_bench.envs.geometry import quat_from_mat
    from h2r_bench.policy.estimator import Trajectory

    return Trajectory(np.asarray(pos, float), _yaw(mats), np.stack([quat_from_mat(m) for m in mats]), np.asarray(opening, float))


def first_close(opening: np.ndarray) -> int | None:
    idx = np.flatnonzero(np.asarray(opening) < CLOSE)
    return int(idx[0]) if len(idx) else None


def stage_of(row: dict) -> str:
    if row["exec_read"]:
        return "succeeds"
    if not row["exec_targets"]:
        causes = []
        if row["retarget_contact_cm"] > 1.0:
            causes.append("offset")
        if row["retarget_yaw_deg"] > 15:
            causes.append("yaw")
        if row["close_frame_delta"] is None or abs(row["close_frame_delta"]) > 2 or row["target_gripper_agreement"] < 85:
            causes.append("grasp timing/opening")
        return "retarget (" + (", ".join(causes) or "other") + ")"
    if not row["exec_tracked"]:
        return "track"
    return "estimator on composite"


def diagnose(model_name: str, split_name: str, clip_ids: list[str], model_args: dict) -> list[dict]:
    from h2r_bench.dataset.layout import load_clips, load_extras
    from h2r_bench.dataset.loader import PairedClipLoader
    from h2r_bench.envs.geometry import mat_from_quat
    from h2r_bench.models import ModelInput, load_model
    from h2r_bench.policy.estimator import load_estimator
    from h2r_bench.policy.rollout import follow, make_env
    from h2r_bench.policy.reading import read_trajectory
    from h2r_bench.splits import resolve_split

    split = resolve_split(split_name)
    meta = {r["clip_id"]: r["meta"] for r in load_clips(split.root)}
    model = load_model(model_name, **model_args)
    estimator = load_estimator(camera=meta[clip_ids[0]]["camera"])
    env = make_env(str(split.root))
    rows = []
    loader = PairedClipLoader(split.root, batch_size=1, clip_ids=clip_ids, with_labels=model.uses_privileged)
    for batch in loader:
        cid = batch.clip_ids[0]
        t0 = time.perf_counter()
        inputs = ModelInput.from_batch(batch, "h2r", [0], with_privileged=model.uses_privileged)
        calib = inputs.calibration[0] if inputs.calibration else None
        out = model.pipeline(inputs.human[0].numpy(), calib, inputs.privileged[0] if inputs.privileged else None,
                             inputs.task[0])
        seconds = time.perf_counter() - t0
        labels = load_extras(split.root, cid, keys=("eef_pose", "gripper", "camera_poses"))
        rec_pos, rec_open = labels["eef_pose"][:, :3].astype(float), labels["gripper"].astype(float)
        rec_yaw = _yaw(np.stack([mat_from_quat(q) for q in labels["eef_pose"][:, 3:7]]))
        row = {"clip_id": cid, "task": meta[cid]["task_name"], "seconds": round(seconds, 1)}
        if not out.targets:
            rows.append({**row, "stage": "no hand", "exec_read": False})
            continue
        side = sorted(out.targets)[0]
        tgt, state = out.targets[side], out.states[side]
        tracked_pos, tracked_open = state[:, :3].astype(float), state[:, 7].astype(float)
        contact = rec_open < CLOSE
        err = np.linalg.norm(tgt.pos - rec_pos, axis=1)
        offset = (tgt.pos - rec_pos)[contact].mean(0) if contact.any() else np.zeros(3)
        read = read_trajectory(estimator, out.video, labels["camera_poses"], meta[cid].get("camera_fovy"))
        rc, tc = first_close(rec_open), first_close(tgt.opening)
        row.update({
            "retarget_cm": round(100 * float(err.mean()), 2),
            "retarget_contact_cm": round(100 * float(err[contact].mean()), 2) if contact.any() else 0.0,
            "retarget_contact_offset_cm": [round(100 * float(v), 2) for v in offset],
            "retarget_yaw_deg": round(float(np.degrees(np.abs(_wrap(_yaw(tgt.mat) - rec_yaw))[contact].mean()))
                                      if contact.any() else 0.0, 1),
            "target_gripper_agreement": round(100 * float(np.mean((tgt.opening < CLOSE) == contact)), 1),
            "close_frame_delta": None if rc is None or tc is None else tc - rc,
            "target_opening_contact_mm": round(1000 * float(tgt.opening[contact].mean()), 1) if contact.any() else None,
            "track_cm": round(100 * float(np.linalg.norm(tracked_pos - tgt.pos, axis=1).mean()), 2),
            "read_vs_tracked_cm": round(100 * float(np.linalg.norm(read.pos - tracked_pos, axis=1).mean()), 2),
            "read_vs_recorded_cm": round(100 * float(np.linalg.norm(read.pos - rec_pos, axis=1).mean()), 2),
            "read_gripper_vs_tracked": round(100 * float(np.mean((read.opening < CLOSE) == (tracked_open < CLOSE))), 1),
        })
        for name, traj in (("targets", trajectory(tgt.pos, tgt.mat, tgt.opening)),
                           ("tracked", trajectory(tracked_pos, tgt.mat, tracked_open)), ("read", read)):
            env.reset(seed=0, options={"split": str(split.root), "clip_id": cid, "plan": out.video})
            row[f"exec_{name}"] = bool(follow(env, traj)[-1][1]["is_success"])
        row["stage"] = stage_of(row)
        rows.append(row)
        print(json.dumps(row), flush=True)
    env.close()
    return rows


def summary(rows: list[dict]) -> str:
    from collections import Counter

    stages = Counter(r["stage"] for r in rows)
    n = len(rows)
    keys = ("retarget_cm", "retarget_contact_cm", "retarget_yaw_deg", "target_gripper_agreement", "track_cm",
            "read_vs_tracked_cm", "read_vs_recorded_cm")
    lines = [f"{n} clips; exec SR: targets {100 * np.mean([r.get('exec_targets', False) for r in rows]):.0f}%, tracked "
             f"{100 * np.mean([r.get('exec_tracked', False) for r in rows]):.0f}%, estimator's read "
             f"{100 * np.mean([r.get('exec_read', False) for r in rows]):.0f}%"]
    lines += [f"  {k}: mean {np.mean([r[k] for r in rows if k in r]):.2f}" for k in keys]
    offsets = np.array([r["retarget_contact_offset_cm"] for r in rows if "retarget_contact_offset_cm" in r])
    if len(offsets):
        lines.append(f"  mean contact offset target - recorded (cm, world x y z): {np.round(offsets.mean(0), 2).tolist()}")
    lines += [f"  stage {s}: {c} ({100 * c / n:.0f}%)" for s, c in stages.most_common()]
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--split", default="sim-h2r/test")
    parser.add_argument("--model", default="masquerade-gt-pose")
    parser.add_argument("--model-arg", action="append", default=[], metavar="KEY=VALUE")
    parser.add_argument("--limit", type=int)
    parser.add_argument("--json", type=Path, help="write the per-clip rows here")
    args = parser.parse_args()
    from h2r_bench.models import parse_model_args
    from h2r_bench.splits import resolve_split

    ids = resolve_split(args.split).clip_ids[: args.limit]
    rows = diagnose(args.model, args.split, ids, parse_model_args(args.model_arg))
    print(summary(rows))
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
