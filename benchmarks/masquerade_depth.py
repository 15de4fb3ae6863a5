"""How far is default Masquerade's estimated hand from the true one, step by step of the depth stage?

Per clip of a sim split (default sim-h2r/test: the calibration never saw it), MediaPipe's hand lifted by PnP
is placed by each prefix of ``baselines/masquerade/depth.py``'s steps, and its grip point (thumb-index
midpoint) is compared with the split's ground-truth hand: over every frame both see the hand, and at the
recorded close (the frame the sim's robot closes its gripper: where the grasp is decided). Also: the 2-D
keypoint error (pixels) and how often the anchor frame (the aperture rule's close) lands within two frames
of the recorded one.

    MUJOCO_GL=egl OMP_NUM_THREADS=1 .venv/bin/python benchmarks/masquerade_depth.py --split sim-h2r/test --limit 24
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

STEPS = ("PnP", "+scale", "+smooth", "+anchor", "+floor", "smooth+floor (no anchor)")


def placements(est, cams, scale, prior, surface):
    """The hand after each prefix of the depth steps (``+floor`` is what the pipeline uses), and without the anchor."""
    from h2r_bench.baselines.masquerade import depth

    out = {"PnP": est, "+scale": depth.along_sight(est, cams, scale)}
    out["+smooth"] = depth.smooth_distance(out["+scale"], cams)
    frame = depth.anchor_frame(out["+smooth"], prior) if prior and prior.grasp_height_m is not None else None
    out["+anchor"] = depth.anchor(out["+smooth"], cams, frame, surface + prior.grasp_height_m)[0] if frame is not None \
        else out["+smooth"]
    out["+floor"] = depth.floor(out["+anchor"], cams, surface + prior.floor_m)[0] if prior else out["+anchor"]
    out["smooth+floor (no anchor)"] = depth.floor(out["+smooth"], cams, surface + prior.floor_m)[0] if prior \
        else out["+smooth"]  # what the anchor adds, measured
    return out, frame


def measure(split_name: str, limit: int | None) -> list[dict]:
    from tqdm import tqdm

    from h2r_bench.baselines.masquerade.calibrate import load_calibration
    from h2r_bench.baselines.masquerade.hands import MediaPipeHands, for_known_arms
    from h2r_bench.baselines.masquerade.retarget import midpoints_and_apertures, transitions
    from h2r_bench.dataset.layout import load_extras
    from h2r_bench.dataset.loader import PairedClipLoader
    from h2r_bench.envs.camera import project
    from h2r_bench.envs.scene import COUNTER_TOP
    from h2r_bench.splits import resolve_split

    split = resolve_split(split_name)
    cal, hands, rows = load_calibration(), MediaPipeHands(), []
    loader = PairedClipLoader(split.root, batch_size=1, with_labels=True)
    for i, batch in enumerate(tqdm(loader, total=min(limit or 10**9, len(split.clip_ids)), desc="clips")):
        if limit is not None and i >= limit:
            break
        cid, meta, calib = batch.clip_ids[0], batch.meta[0], batch.calibration[0]
        gt = np.asarray(batch.labels[0]["hand_keypoints"][:, 0], float)
        gt[np.all(gt == 0, axis=(1, 2))] = np.nan
        track = for_known_arms(hands(batch.human[0].numpy(), calib, None), calib)[0].get("right")
        row = {"clip_id": cid, "task": meta["task_name"], "frames_seen": 0}
        if track is None or not track.present.any():
            rows.append(row)
            continue
        seen = track.present & np.isfinite(gt).all(axis=(1, 2))
        pos, mat = calib.mujoco_poses(len(gt))
        px = project(gt, pos[:, None], mat[:, None], calib.fovy_deg, calib.width, calib.height)
        cams = calib.poses(len(gt))[:, :3, 3]
        name, prior = cal.for_task(batch.task[0], "mediapipe")
        placed, frame = placements(track.kp3d, cams, cal.depth_scale("mediapipe", calib.is_still()),
                                   prior.depth_prior, COUNTER_TOP)
        gripper = load_extras(split.root, cid, keys=("gripper",))["gripper"]
        close, _ = transitions(np.asarray(gripper) < 0.07)
        true_mid, _ = midpoints_and_apertures(gt)
        row.update(frames_seen=int(seen.sum()), px_error=float(np.linalg.norm(px - track.kp2d, axis=-1)[seen].mean()),
                   anchor_frame=frame, recorded_close=close, entry=name)
        for step, kp in placed.items():
            mid, _ = midpoints_and_apertures(kp)
            err = np.linalg.norm(mid - true_mid, axis=1) * 100
            row[f"{step}_cm"] = float(err[seen].mean()) if seen.any() else None
            row[f"{step}_close_cm"] = float(err[close]) if close is not None and seen[close] else None
        rows.append(row)
    return rows


def table(rows: list[dict]) -> str:
    seen = [r for r in rows if r["frames_seen"]]
    lines = [f"{len(seen)} of {len(rows)} clips with the hand seen; 2-D keypoint error "
             f"{np.mean([r['px_error'] for r in seen]):.1f} px",
             "| step | grip point error, every seen frame (cm) | at the recorded close (cm) |", "|---|---|---|"]
    for step in STEPS:
        every = [r[f"{step}_cm"] for r in seen]
        close = [r[f"{step}_close_cm"] for r in seen if r[f"{step}_close_cm"] is not None]
        lines.append(f"| {step} | {np.mean(every):.1f} | {np.mean(close):.1f} (n={len(close)}) |")
    tasks = sorted({r["task"] for r in seen})
    lines += ["", "| task | clips | at the close, +scale (cm) | at the close, all steps (cm) | anchor within 2 frames |",
              "|---|---|---|---|---|"]
    for t in tasks:
        rs = [r for r in seen if r["task"] == t]
        c0 = [r["+scale_close_cm"] for r in rs if r["+scale_close_cm"] is not None]
        c1 = [r["+floor_close_cm"] for r in rs if r["+floor_close_cm"] is not None]
        near = [r for r in rs if r["recorded_close"] is not None]
        hit = sum(r["anchor_frame"] is not None and abs(r["anchor_frame"] - r["recorded_close"]) <= 2 for r in near)
        lines.append(f"| {t} | {len(rs)} | {np.mean(c0) if c0 else float('nan'):.1f} | "
                     f"{np.mean(c1) if c1 else float('nan'):.1f} | {hit} of {len(near)} |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--split", default="sim-h2r/test")
    parser.add_argument("--limit", type=int, help="the first N clips (default: all)")
    parser.add_argument("--json", type=Path, help="write the per-clip rows here")
    args = parser.parse_args()
    rows = measure(args.split, args.limit)
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))
    print(table(rows))


if __name__ == "__main__":
    main()
