"""Convert the folder-pair layout (what Mitty's trainer reads) into one h2r-bench split.

``--human DIR`` and ``--robot DIR`` hold videos paired by sorted file name; ``--first DIR``
optionally holds one first-frame image per pair (stored as the clip's ``first_frame`` extra, served
to ``hi2r`` models instead of the robot video's frame 0); a caption ``<robot stem>.txt`` next to
each robot video is the task text. Each pair yields its first protocol clip.
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from h2r_bench.dataset.record import PairedClip
from h2r_bench.errors import SourceError
from h2r_bench.protocol import PROTOCOL, ClipSpec, clip_starts, conform_clip, conform_picked
from h2r_bench.video import read_video

VIDEO_SUFFIXES = {".mp4", ".mov", ".avi", ".mkv", ".webm"}
IMAGE_SUFFIXES = {".png", ".jpg", ".jpeg", ".webp"}


def _listing(folder: Path | None, suffixes: set[str], what: str) -> list[Path]:
    if folder is None:
        return []
    folder = Path(folder)
    if not folder.is_dir():
        raise SourceError(folder, f"the {what} folder does not exist")
    files = sorted(p for p in folder.iterdir() if p.suffix.lower() in suffixes)
    if not files:
        raise SourceError(folder, f"holds no {what} files ({', '.join(sorted(suffixes))})")
    return files


def pair_files(human: Path, robot: Path, first: Path | None = None) -> list[tuple[Path, Path, Path | None]]:
    """(human, robot, first-frame) triples paired by sorted name; mismatched counts are an error."""
    h = _listing(human, VIDEO_SUFFIXES, "human video")
    r = _listing(robot, VIDEO_SUFFIXES, "robot video")
    f = _listing(first, IMAGE_SUFFIXES, "first-frame image")
    if len(h) != len(r):
        raise SourceError(human, f"{len(h)} human videos but {len(r)} robot videos in {robot}; they pair by sorted name")
    if first is not None and len(f) != len(r):
        raise SourceError(first, f"{len(f)} first-frame images for {len(r)} video pairs")
    return [(a, b, f[i] if f else None) for i, (a, b) in enumerate(zip(h, r, strict=True))]


def _first_clip(path: Path, spec: ClipSpec) -> tuple[np.ndarray, float]:
    frames, timestamps = read_video(path)
    timestamps = timestamps - timestamps[0]
    start = clip_starts(timestamps, spec, max_clips=1, source=path)[0]
    return conform_clip(frames, timestamps, start, spec), float(timestamps[-1])


def _read_image(path: Path, spec: ClipSpec) -> np.ndarray:
    import cv2

    image = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if image is None:
        raise SourceError(path, "cannot be read as an image")
    return conform_picked(image[None], spec, channel_order="bgr")[0]


def folder_clips(
    human: Path, robot: Path, first: Path | None = None, *, prefix: str = "pair", spec: ClipSpec = PROTOCOL,
    default_task: str = "perform the task shown by the human",
) -> Iterator[PairedClip]:
    """One `PairedClip` per pair of videos; raises `SourceError` naming the file on bad input."""
    for h_path, r_path, f_path in pair_files(human, robot, first):
        h_clip, h_duration = _first_clip(h_path, spec)
        r_clip, r_duration = _first_clip(r_path, spec)
        if abs(h_duration - r_duration) > 1.0 / spec.fps:
            raise SourceError(
                r_path, f"lasts {r_duration:.2f} s but its human video {h_path.name} lasts {h_duration:.2f} s; a pair must be in sync"
            )
        caption = r_path.with_suffix(".txt")
        task = caption.read_text().strip() if caption.is_file() else default_task
        extras = {"first_frame": _read_image(f_path, spec)} if f_path is not None else {}
        yield PairedClip(
            clip_id=re.sub(r"[^A-Za-z0-9._-]+", "-", f"{prefix}-{r_path.stem}").strip(".-"),
            task=task or default_task,
            human=h_clip,
            robot=r_clip,
            meta={"source": "folders", "human_file": str(h_path), "robot_file": str(r_path),
                  "first_frame_file": str(f_path) if f_path else None, "caption": caption.is_file()},
            extras=extras,
        )
