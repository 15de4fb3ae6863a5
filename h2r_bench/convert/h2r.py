"""Convert Human2Robot (H&R) HDF5 episodes into the ``h2r/train`` and ``h2r/test`` splits.

Source layout: ``<src>/<category>/<task>/episode_N.hdf5`` with ``/cam_data/human_camera`` and
``/cam_data/robot_camera`` (uint8 BGR, T x H x W x 3, ~30 Hz), ``/end_position``,
``/gripper_state``, ``/action`` and ``/timestamp``.

* BGR -> RGB, resampled to 8 FPS by nearest timestamp, resized and center-cropped to 416 x 224.
* Episodes too short for one clip are filtered out and counted; longer ones give several clips.
* Test = whole episodes drawn in a seeded order until ``num_test`` clips (default 500), so no
  episode contributes to both splits; clips of the last drawn episode beyond ``num_test`` are dropped.
* Task text = category and task folder names (``grab_cube/red_left`` -> "grab cube, red left").
* ``observation.state`` = end position + gripper state; ``action`` = ``/action`` where present.
"""

from __future__ import annotations

import logging
import random
import re
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from h2r_bench.dataset.record import PairedClip
from h2r_bench.errors import SourceError, TooShortError
from h2r_bench.protocol import PROTOCOL, ClipSpec, clip_indices, clip_starts, conform_picked

log = logging.getLogger(__name__)

HUMAN_CAMERA = "/cam_data/human_camera"
ROBOT_CAMERA = "/cam_data/robot_camera"
REQUIRED_KEYS = (HUMAN_CAMERA, ROBOT_CAMERA)
SOURCE_FPS = 30.0


@dataclass
class Episode:
    path: Path
    category: str
    task: str
    index: int

    @property
    def task_text(self) -> str:
        words = self.category.replace("_", " ")
        detail = self.task.replace("_", " ")
        return words if detail in ("", words) else f"{words}, {detail}"

    @property
    def id_stem(self) -> str:
        stem = f"h2r-{self.category}-{self.task}-ep{self.index}"
        return re.sub(r"[^A-Za-z0-9._-]+", "-", stem)


@dataclass
class ConversionReport:
    episodes: int = 0
    too_short: list[str] = field(default_factory=list)
    train_clips: int = 0
    test_clips: int = 0
    dropped_for_leakage: int = 0


def find_episodes(src: Path) -> list[Episode]:
    """Every ``<category>/<task>/episode_N.hdf5`` under ``src``, sorted."""
    src = Path(src)
    if not src.is_dir():
        raise SourceError(src, "not a directory")
    episodes = []
    for path in sorted(src.rglob("episode_*.hdf5")):
        match = re.fullmatch(r"episode_(\d+)\.hdf5", path.name)
        if not match:
            continue
        rel = path.relative_to(src).parts
        category, task = (rel[-3], rel[-2]) if len(rel) >= 3 else (rel[-2] if len(rel) == 2 else "unknown", "")
        episodes.append(Episode(path, category, task, int(match.group(1))))
    if not episodes:
        raise SourceError(src, "holds no <category>/<task>/episode_N.hdf5 files")
    return episodes


def _timestamps(f, path: Path, length: int) -> np.ndarray:
    """Source timestamps in seconds: ``/timestamp`` when it is in seconds, else frame index / 30 Hz."""
    if "timestamp" in f:
        ts = np.asarray(f["timestamp"][()], dtype=np.float64).reshape(-1)
        if len(ts) == length and length > 1:
            step = float(np.median(np.diff(ts)))
            if 1 / 240 <= step <= 1.0 and np.all(np.diff(ts) >= 0):
                return ts - ts[0]
            log.debug("%s: /timestamp spacing %.4g is not seconds; using %g Hz", path, step, SOURCE_FPS)
    return np.arange(length, dtype=np.float64) / SOURCE_FPS


def _labels(f, path: Path, length: int, indices: np.ndarray) -> tuple[np.ndarray | None, np.ndarray | None]:
    parts = []
    for key in ("end_position", "gripper_state"):
        if key in f:
            array = np.asarray(f[key][()], dtype=np.float32)
            array = array.reshape(len(array), -1)
            if len(array) != length:
                raise SourceError(path, f"/{key} has {len(array)} rows but the videos have {length} frames")
            parts.append(array[indices])
    state = np.concatenate(parts, axis=1) if parts else None
    action = None
    if "action" in f:
        array = np.asarray(f["action"][()], dtype=np.float32)
        array = array.reshape(len(array), -1)
        if len(array) == length:
            action = array[indices]
    return state, action


def _open(path: Path):
    import h5py

    try:
        return h5py.File(path, "r")
    except OSError as err:
        raise SourceError(path, f"cannot be opened as HDF5 ({err})") from err


def _checked(f, path: Path, spec: ClipSpec):
    """The two camera datasets, source timestamps and clip start times of an open episode."""
    missing = [k for k in REQUIRED_KEYS if k not in f]
    if missing:
        raise SourceError(path, f"missing key(s) {', '.join(missing)}; an H&R episode needs {', '.join(REQUIRED_KEYS)}")
    human, robot = f[HUMAN_CAMERA], f[ROBOT_CAMERA]
    for dset in (human, robot):
        if dset.ndim != 4 or dset.shape[-1] != 3 or dset.dtype != np.uint8:
            raise SourceError(path, f"{dset.name} must be uint8 T x H x W x 3, got {dset.shape} {dset.dtype}")
        if dset.shape[0] == 0:
            raise SourceError(path, f"{dset.name} has zero frames")
    if human.shape[0] != robot.shape[0]:
        raise SourceError(path, f"human camera has {human.shape[0]} frames but robot camera has {robot.shape[0]}")
    timestamps = _timestamps(f, path, human.shape[0])
    return human, robot, timestamps, clip_starts(timestamps, spec, source=path)


def count_clips(episode: Episode, spec: ClipSpec = PROTOCOL) -> int:
    """Clips the episode yields (reads no pixels); raises `SourceError` / `TooShortError`."""
    with _open(episode.path) as f:
        return len(_checked(f, episode.path, spec)[3])


def episode_clips(episode: Episode, spec: ClipSpec = PROTOCOL) -> Iterator[PairedClip]:
    """Protocol clips of one episode; raises `SourceError` (or `TooShortError`) naming the file."""
    path = episode.path
    with _open(path) as f:
        human, robot, timestamps, starts = _checked(f, path, spec)
        length = human.shape[0]
        for k, start in enumerate(starts):
            indices = clip_indices(timestamps, start, spec)
            unique, inverse = np.unique(indices, return_inverse=True)  # h5py reads sorted unique rows
            try:
                h = human[unique][inverse]
                r = robot[unique][inverse]
            except OSError as err:
                raise SourceError(path, f"reading the camera data failed ({err}); the file is truncated or corrupt") from err
            state, action = _labels(f, path, length, indices)
            yield PairedClip(
                clip_id=f"{episode.id_stem}-c{k}",
                task=episode.task_text,
                human=conform_picked(h, spec, channel_order="bgr"),
                robot=conform_picked(r, spec, channel_order="bgr"),
                state=state,
                action=action,
                meta={
                    "source": "h2r",
                    "source_file": str(path),
                    "category": episode.category,
                    "task_name": episode.task,
                    "episode": episode.index,
                    "clip_in_episode": k,
                    "start_s": float(start),
                    "state_names": _state_names(f),
                },
            )


def convert_h2r(
    src: Path, out: Path, *, num_test: int = 500, seed: int = 0, spec: ClipSpec = PROTOCOL,
    overwrite: bool = False, progress: bool = True,
) -> ConversionReport:
    """Write ``out/train`` and ``out/test`` from the H&R episodes under ``src``.

    Every episode is checked (keys, shapes, lengths) before anything is written, so a bad file
    fails the run up front, naming the file.
    """
    from tqdm import tqdm

    from h2r_bench.dataset.writer import write_paired_dataset

    from h2r_bench.dataset.writer import check_out

    for split in ("test", "train"):
        check_out(Path(out) / split, overwrite=overwrite, inputs=[src])
    episodes = find_episodes(src)
    report = ConversionReport(episodes=len(episodes))
    counts: dict[int, int] = {}
    for i, episode in enumerate(tqdm(episodes, desc="checking episodes", unit="ep", disable=not progress)):
        try:
            counts[i] = count_clips(episode, spec)
        except TooShortError as err:
            report.too_short.append(f"{episode.path}: {err.reason}")
    if not counts:
        raise SourceError(src, f"none of the {len(episodes)} episodes is long enough for one clip")
    test_eps, overshoot = assign_test_episodes(counts, num_test, seed)
    report.dropped_for_leakage = overshoot
    report.test_clips = sum(counts[e] for e in test_eps) - overshoot
    report.train_clips = sum(n for e, n in counts.items() if e not in test_eps)

    def clips(indices: list[int], limit: int | None) -> Iterator[PairedClip]:
        n = 0
        for i in indices:
            for clip in episode_clips(episodes[i], spec):
                if limit is not None and n >= limit:
                    return
                n += 1
                yield clip

    info = {"seed": seed, "num_test": num_test, "too_short": len(report.too_short)}
    for split, indices, limit, total in (
        ("test", sorted(test_eps), num_test, report.test_clips),
        ("train", sorted(set(counts) - test_eps), None, report.train_clips),
    ):
        if total == 0:
            log.warning("h2r/%s gets no clips (only %d clips in all); not written", split, sum(counts.values()))
            continue
        write_paired_dataset(
            Path(out) / split, clips(indices, limit), repo_id=f"h2r-bench/h2r-{split}", split=f"h2r/{split}",
            source="h2r", spec=spec, progress=progress, expected=total, overwrite=overwrite, extra_info=info,
            inputs=[src],
        )
    return report


def _state_names(f) -> list[str]:
    names = []
    for key in ("end_position", "gripper_state"):
        if key in f:
            width = int(np.prod(f[key].shape[1:])) if f[key].ndim > 1 else 1
            names += [key] if width == 1 else [f"{key}_{i}" for i in range(width)]
    return names


def assign_test_episodes(clip_counts: dict[int, int], num_test: int, seed: int) -> tuple[set[int], int]:
    """Episode indices drawn (seeded) for test until ``num_test`` clips, and how many clips the last one overshoots."""
    order = sorted(clip_counts)
    random.Random(seed).shuffle(order)
    chosen, total = set(), 0
    for ep in order:
        if total >= num_test:
            break
        chosen.add(ep)
        total += clip_counts[ep]
    return chosen, max(0, total - num_test)
