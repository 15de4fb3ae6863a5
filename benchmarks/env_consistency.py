"""Consistency of H2R-Kitchen-v0 with the sim data: replay every clip's recorded actions, compare with its robot video.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/env_consistency.py [--split sim-h2r/test] [--clips N]

Per clip: the per-frame PSNR (dB, RGB on [0, 1]) between the env's rendered frames and the split's
stored robot video, and whether the replay passes the task's success test. Frame 0 is the same state
in both, so its PSNR is the stored video's own coding loss (the split's videos are lossy AV1).
"""

from __future__ import annotations

import argparse
import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402


def main() -> None:
    import gymnasium

    import h2r_bench  # noqa: F401
    from h2r_bench.dataset.loader import PairedClipDataset
    from h2r_bench.envs.kitchen_env import normalize_action
    from h2r_bench.splits import resolve_split

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--split", default="sim-h2r/tiny")
    parser.add_argument("--clips", type=int)
    args = parser.parse_args()
    split = resolve_split(args.split)
    ds = PairedClipDataset(split.root, with_labels=True)
    env = gymnasium.make("H2R-Kitchen-v0", split=str(split.root)).unwrapped
    per_frame, ok, first = [], [], []
    for cid in ds.clip_ids[: args.clips]:
        clip = ds.clip(cid)
        obs, _ = env.reset(seed=0, options={"clip_id": cid})
        frames = [obs["image"]]
        for a in normalize_action(clip.action[1:]):
            obs, _, _, _, info = env.step(a)
            frames.append(obs["image"])
        mse = ((np.stack(frames) / 255.0 - clip.robot / 255.0) ** 2).reshape(len(frames), -1).mean(1)
        psnr = 10 * np.log10(1 / np.maximum(mse, 1e-10))
        per_frame.append(psnr)
        first.append(psnr[0])
        ok.append(info["is_success"])
        print(f"{cid} {clip.meta['task_name']:<10} success {info['is_success']!s:<5} PSNR min {psnr.min():.1f} "
              f"mean {psnr.mean():.1f} frame0 {psnr[0]:.1f} dB", flush=True)
    env.close()
    allp = np.stack(per_frame)
    print(f"{len(ok)} clips of {split.name}: replay success {sum(ok)}/{len(ok)}; per-frame PSNR mean {allp.mean():.2f} dB, "
          f"min {allp.min():.2f}, 5th percentile {np.percentile(allp, 5):.2f}; frame 0 (coding loss only) mean {np.mean(first):.2f}")
    print("mean PSNR by frame: " + " ".join(f"{v:.1f}" for v in allp.mean(0)))


if __name__ == "__main__":
    main()
