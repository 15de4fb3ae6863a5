"""Where the board's "counted clip" gates sit: a clip counts for the ranking rule only where its video shows a robot
in the clip's own scene (``h2r_bench.leaderboard.counting``).

Measured on the **train splits** (never a test split), from the two kinds of video the gates must tell apart:

* the scene gate (PSNR against the clip's reference robot video, ``SCENE_PSNR_DB``): the clip's own human video
  (the right scene, the wrong embodiment: the least a same-scene video can share with the reference) against
  another clip's robot video (the next clip of the split: a robot, the wrong scene);
* the robot gate (``ROBOT_FRAMES``, the share of frames where the pose estimator finds a gripper): the reference
  robot videos against the same clips' human videos.

    MUJOCO_GL=egl OMP_NUM_THREADS=1 .venv/bin/python benchmarks/counted_clips.py --clips 40
    .venv/bin/python benchmarks/counted_clips.py --split sim-h2r/tiny --clips 4                # smoke
"""

from __future__ import annotations

import argparse
import sys

import numpy as np


def measure(split: str, clips: int) -> dict[str, np.ndarray]:
    """Per clip of the first ``clips``: PSNR of the human video and of the next clip's robot video against the
    reference, and the frames with a gripper found in the robot and in the human video."""
    from h2r_bench.dataset.layout import HUMAN_KEY, load_clips, load_extras
    from h2r_bench.dataset.loader import PairedClipDataset
    from h2r_bench.metrics.pixel import pixel_metrics
    from h2r_bench.policy.execute import prepare
    from h2r_bench.policy.reading import TrajectoryCache, default_cache_dir, read_trajectory

    local, _, estimator = prepare(split)
    cache = TrajectoryCache(default_cache_dir(), estimator)
    dataset = PairedClipDataset(local.root)
    meta = {row["clip_id"]: row.get("meta", {}) for row in load_clips(local.root)}
    ids = local.clip_ids[:clips + 1]
    out: dict[str, list[float]] = {k: [] for k in ("human_psnr", "other_psnr", "robot_found", "human_found")}
    for i, cid in enumerate(ids[:clips]):
        robot, human = dataset.video(cid), dataset.video(cid, key=HUMAN_KEY)
        other = dataset.video(ids[(i + 1) % len(ids)])
        out["human_psnr"].append(pixel_metrics(human, robot)["psnr"])
        out["other_psnr"].append(pixel_metrics(other[:len(robot)], robot[:len(other)])["psnr"])
        poses = load_extras(local.root, cid, keys=("camera_poses",))["camera_poses"]
        for key, video in (("robot_found", robot), ("human_found", human)):
            traj = read_trajectory(estimator, video, poses, meta[cid].get("camera_fovy"), cache)
            out[key].append(float(np.mean(traj.shows_gripper)))
    return {k: np.array(v) for k, v in out.items()}


def main() -> int:
    from h2r_bench.leaderboard.counting import ROBOT_FRAMES, SCENE_PSNR_DB

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--split", action="append", help="a sim split (default: sim-h2r/train and sim-epic/train)")
    parser.add_argument("--clips", type=int, default=40, help="the first N clips of each split")
    args = parser.parse_args()
    for split in args.split or ("sim-h2r/train", "sim-epic/train"):
        m = measure(split, args.clips)
        h, o = m["human_psnr"], m["other_psnr"]
        print(f"{split}: {len(h)} clips. PSNR against the reference (dB): the clip's human video min {h.min():.2f} / "
              f"5th pct {np.percentile(h, 5):.2f} / median {np.median(h):.2f}; another clip's robot video median "
              f"{np.median(o):.2f} / 95th pct {np.percentile(o, 95):.2f} / max {o.max():.2f}. At the gate "
              f"{SCENE_PSNR_DB:.1f} dB: human videos below it {int((h < SCENE_PSNR_DB).sum())}, other clips' videos at "
              f"or above it {int((o >= SCENE_PSNR_DB).sum())}.")
        r, u = m["robot_found"], m["human_found"]
        print(f"{split}: share of frames with a gripper found: robot videos min {r.min():.3f} / median "
              f"{np.median(r):.3f}; human videos median {np.median(u):.3f} / max {u.max():.3f}. At the gate "
              f"{ROBOT_FRAMES:.2f}: robot videos below it {int((r < ROBOT_FRAMES).sum())}, human videos at or above "
              f"it {int((u >= ROBOT_FRAMES).sum())}.")
    return 0


if __name__ == "__main__":
    sys.exit(main())
