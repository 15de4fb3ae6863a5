"""Contact sheets of sim clips: a few frames, the human row over the robot row, one PNG per task.

    python -m h2r_bench.envs.contact_sheet --out docs/sim [--frames 8,17,26,36] [--scale 0.42]

Each sheet shows the fixed-camera pair (sim-h2r) above the egocentric pair (sim-epic) of one task,
using clip ``i`` of the tiny splits, whose task is ``TASK_NAMES[i]``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np


def sheet(clips, frames: list[int], scale: float) -> np.ndarray:
    """Rows: for each clip, its human frames then its robot frames; RGB uint8."""
    import cv2

    rows = []
    for clip in clips:
        for video in (clip.human, clip.robot):
            tiles = [cv2.resize(video[k], None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA) for k in frames]
            rows.append(np.concatenate(tiles, axis=1))
    return np.concatenate(rows, axis=0)


def main(argv: list[str] | None = None) -> None:
    import cv2

    from h2r_bench.envs import TASK_NAMES, generate_clips

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("docs/sim"))
    parser.add_argument("--frames", default="8,17,26,36")
    parser.add_argument("--scale", type=float, default=0.42)
    args = parser.parse_args(argv)
    frames = [int(k) for k in args.frames.split(",")]
    args.out.mkdir(parents=True, exist_ok=True)
    for index, task in enumerate(TASK_NAMES):
        clips = [next(generate_clips(split, 1, start=index)) for split in ("sim-h2r/tiny", "sim-epic/tiny")]
        assert all(c.meta["task_name"] == task for c in clips)
        path = args.out / f"{task}.png"
        cv2.imwrite(str(path), sheet(clips, frames, args.scale)[..., ::-1], [cv2.IMWRITE_PNG_COMPRESSION, 9])
        print(f"{path}: {path.stat().st_size // 1024} KB ({', '.join(c.clip_id for c in clips)})")


if __name__ == "__main__":
    main()
