"""Convert the folder-pair layout (what Mitty's trainer reads) into one h2r-bench split.

``--human DIR`` and ``--robot DIR`` hold videos paired by file stem (``a.mp4`` with ``a.mov``);
``--first DIR`` optionally holds one first-frame image per pair, by the same stem (stored as the clip's ``first_frame`` extra, served
to ``hi2r`` models instead of the robot video's frame 0); a caption ``<robot stem>.txt`` next to
each robot video is the task text. Each pair yields its first protocol clip.

Everything that can be checked without decoding is checked before the first clip is encoded, and
all of it is reported at once: unmatched stems in any folder, two files with one stem, names whose
clip ids collide or are not allowed, and captions that are not UTF-8.
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from h2r_bench.dataset.record import PairedClip, check_clip_id
from h2r_bench.errors import SourceError
from h2r_bench.protocol import PROTOCOL, ClipSpec, clip_starts, conform_clip, conform_picked
from h2r_bench.video import read_video

VIDEO_SUFFIXES = {".mp4", ".mov", ".avi", ".mkv", ".webm"}
IMAGE_SUFFIXES = {".png", ".jpg", ".jpeg", ".webp"}


@dataclass(frozen=True)
class FolderPair:
    clip_id: str
    human: Path
    robot: Path
    first: Path | None
    task: str | None  # the caption, or None when the robot video has none


def _listing(folder: Path | None, suffixes: set[str], what: str, problems: list[str]) -> dict[str, Path]:
    """``{stem: path}`` of the files of ``folder`` with one of ``suffixes``; two files with one stem are a problem."""
    if folder is None:
        return {}
    folder = Path(folder)
    if not folder.is_dir():
        raise SourceError(folder, f"the {what} folder does not exist")
    by_stem: dict[str, list[Path]] = {}
    for p in sorted(folder.iterdir()):
        if p.suffix.lower() in suffixes and p.is_file():
            by_stem.setdefault(p.stem, []).append(p)
    if not by_stem:
        raise SourceError(folder, f"holds no {what} files ({', '.join(sorted(suffixes))})")
    for stem, paths in by_stem.items():
        if len(paths) > 1:
            problems.append(f"{folder}: {len(paths)} {what} files with the stem {stem!r}: {', '.join(p.name for p in paths)}")
    return {stem: paths[0] for stem, paths in by_stem.items()}


def _unmatched(found: dict[str, Path], others: list[tuple[str, dict[str, Path]]], what: str) -> list[str]:
    lines = []
    for stem, path in sorted(found.items()):
        lacking = [name for name, listing in others if stem not in listing]
        if lacking:
            lines.append(f"{path}: no {' or '.join(lacking)} with the stem {stem!r}")
    return lines


def clip_id_for(prefix: str, stem: str) -> str:
    return re.sub(r"[^A-Za-z0-9._-]+", "-", f"{prefix}-{stem}").strip(".-")


def plan_pairs(human: Path, robot: Path, first: Path | None = None, *, prefix: str = "pair") -> list[FolderPair]:
    """Pair the folders by stem and check names and captions; raise one `SourceError` listing every problem."""
    problems: list[str] = []
    h = _listing(human, VIDEO_SUFFIXES, "human video", problems)
    r = _listing(robot, VIDEO_SUFFIXES, "robot video", problems)
    f = _listing(first, IMAGE_SUFFIXES, "first-frame image", problems)
    folders = [("human video", h), ("robot video", r)] + ([("first-frame image", f)] if first is not None else [])
    for what, listing in folders:
        problems += _unmatched(listing, [(w, lst) for w, lst in folders if lst is not listing], what)
    pairs: list[FolderPair] = []
    owner: dict[str, Path] = {}
    for stem in sorted(set(h) & set(r) & (set(f) if first is not None else set(r))):
        clip_id = clip_id_for(prefix, stem)
        try:
            check_clip_id(clip_id)
        except ValueError as err:
            problems.append(f"{r[stem]}: the name gives {err}")
            continue
        if clip_id.lower() in owner:
            problems.append(f"{r[stem]} and {owner[clip_id.lower()]}: both give the clip id {clip_id!r}; rename one")
            continue
        owner[clip_id.lower()] = r[stem]
        caption = r[stem].with_suffix(".txt")
        task = None
        if caption.is_file():
            try:
                task = caption.read_bytes().decode("utf-8").strip()
            except UnicodeDecodeError as err:
                problems.append(f"{caption}: not UTF-8 text (byte {err.start}); save the caption as UTF-8")
        pairs.append(FolderPair(clip_id, h[stem], r[stem], f.get(stem) if first is not None else None, task))
    if problems:
        raise SourceError(robot, f"{len(problems)} problem(s) before encoding; pairs match by file stem:\n  - "
                          + "\n  - ".join(problems))
    return pairs


def pair_files(human: Path, robot: Path, first: Path | None = None) -> list[tuple[Path, Path, Path | None]]:
    """(human, robot, first-frame) triples paired by file stem (see `plan_pairs`)."""
    return [(p.human, p.robot, p.first) for p in plan_pairs(human, robot, first)]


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
    for pair in plan_pairs(human, robot, first, prefix=prefix):
        h_path, r_path, f_path = pair.human, pair.robot, pair.first
        h_clip, h_duration = _first_clip(h_path, spec)
        r_clip, r_duration = _first_clip(r_path, spec)
        if abs(h_duration - r_duration) > 1.0 / spec.fps:
            raise SourceError(
                r_path, f"lasts {r_duration:.2f} s but its human video {h_path.name} lasts {h_duration:.2f} s; a pair must be in sync"
            )
        extras = {"first_frame": _read_image(f_path, spec)} if f_path is not None else {}
        yield PairedClip(
            clip_id=pair.clip_id,
            task=pair.task or default_task,
            human=h_clip,
            robot=r_clip,
            meta={"source": "folders", "human_file": str(h_path), "robot_file": str(r_path),
                  "first_frame_file": str(f_path) if f_path else None, "caption": pair.task is not None},
            extras=extras,
        )
