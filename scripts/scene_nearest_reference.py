"""Could a scene test that compares a video with *every* clip's reference tell another clip's video from a method's?

The board's scene gate (``h2r_bench.leaderboard.counting``) is one absolute number, the video's PSNR against its own
clip's reference, and on the fixed camera it lets another clip's robot video through (docs/metrics.md, "Counted
clips"): whole-frame PSNR does not see which clip of one kitchen a frame is from. This script measures the candidate
that asks the question directly and needs nothing a real split lacks: is the clip's own reference the **nearest** of
the split's references to the video? Per clip, the *margin* is the video's PSNR against its own reference minus its
highest PSNR against any other clip's reference (both on frames area-averaged by ``--shrink``, MSE over the whole
clip); the clip passes where the margin is above 0.

Reads the videos `make board` (``runs/board``) and `scripts/validity_table.py` (``runs/validity``) left, and the
split's own human videos (the least a right-scene video shares with its reference); per set of videos, the share
of clips that pass and the lowest, 5th-percentile and median margins. Folders that lack one of the clips are left
out.

    .venv/bin/python scripts/scene_nearest_reference.py --split sim-epic/seen --clips 24
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np


def shrink(video: np.ndarray, factor: int) -> np.ndarray:
    """(T, H, W, 3) uint8 -> (T, H // f, W // f, 3) float32, each output pixel the mean of an f x f block."""
    t, h, w, c = video.shape
    h, w = h // factor * factor, w // factor * factor
    blocks = video[:, :h, :w].reshape(t, h // factor, factor, w // factor, factor, c)
    return blocks.mean(axis=(2, 4), dtype=np.float32)


def psnr_against(video: np.ndarray, references: np.ndarray) -> np.ndarray:
    """PSNR (dB; MSE over the whole clip, peak 255) of one shrunk video against each of ``references``."""
    mse = ((references - video[None]) ** 2).mean(axis=(1, 2, 3, 4))
    return 10 * np.log10(255.0**2 / np.maximum(mse, 1e-10))


def margins(videos, refs: np.ndarray, factor: int) -> np.ndarray:
    """Per clip (``videos``: clip i's video, in the order of the first ``len`` references): PSNR against its own
    reference minus the highest against another clip's."""
    out = []
    for i, video in enumerate(videos):
        psnr = psnr_against(shrink(video, factor), refs)
        out.append(psnr[i] - np.delete(psnr, i).max())
    return np.array(out)


def report(name: str, m: np.ndarray) -> None:
    print(f"{name:<52} {np.mean(m > 0) * 100:5.1f}% {m.min():+11.2f} {np.percentile(m, 5):+8.2f} {np.median(m):+8.2f}")


def main() -> int:
    from h2r_bench.dataset.layout import HUMAN_KEY
    from h2r_bench.dataset.loader import PairedClipDataset
    from h2r_bench.predictions import load_prediction
    from h2r_bench.splits import resolve_split

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--split", default="sim-epic/seen")
    parser.add_argument("--clips", type=int, default=24, help="the first N clips (the validity panel's probes: 24)")
    parser.add_argument("--shrink", type=int, default=4, help="area-average f x f pixel blocks first (default 4)")
    parser.add_argument("--board-runs", type=Path, default=Path("runs/board"))
    parser.add_argument("--validity-runs", type=Path, default=Path("runs/validity"))
    args = parser.parse_args()

    split = resolve_split(args.split)
    dataset = PairedClipDataset(split.root)
    # Every clip of the split is a candidate "nearest" reference, not only the first N.
    all_ids = dataset.clip_ids
    refs = np.stack([shrink(dataset.video(c), args.shrink) for c in all_ids])
    clip_ids = all_ids[: args.clips]
    tag = args.split.replace("/", "__")
    entries = sorted(p.parent for p in args.board_runs.glob(f"*__{tag}__*/predictions/.")) + sorted(
        p.parent for p in (args.validity_runs / tag).glob("*/predictions/."))
    print(f"{args.split}: {len(clip_ids)} clips against the {len(all_ids)} references, frames shrunk {args.shrink}x")
    print(f"{'videos':<52} {'pass':>6} {'min margin':>11} {'5th pct':>8} {'median':>8}  (dB)")
    report("the clip's own human video (from the split)", margins(
        (dataset.video(c, key=HUMAN_KEY) for c in clip_ids), refs, args.shrink))
    for folder in entries:
        pred = folder / "predictions"
        if all((pred / f"{c}.mp4").is_file() for c in clip_ids):
            report(folder.name, margins((load_prediction(pred, c) for c in clip_ids), refs, args.shrink))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
