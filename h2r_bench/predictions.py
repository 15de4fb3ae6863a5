"""A folder of predictions: ``<clip_id>.mp4`` per clip, checked against a split before evaluation.

Every problem is collected (missing, extra or duplicate clip ids, wrong frame count, fps or size)
and reported at once. With ``resample`` a prediction of another length, rate or size is brought to
the protocol (nearest-timestamp resampling, resize + center crop) instead of rejected.
"""

from __future__ import annotations

import logging
from collections import defaultdict
from pathlib import Path

import numpy as np

from h2r_bench.dataset.record import check_clip_id
from h2r_bench.errors import PredictionError, TooShortError, VideoError
from h2r_bench.protocol import PROTOCOL, ClipSpec, clip_starts, conform_clip
from h2r_bench.text import near_names
from h2r_bench.video import probe_video, read_video, write_video

log = logging.getLogger(__name__)
PREDICTION_SUFFIX = ".mp4"
RESAMPLE_HINT = "Fix the files, or pass --resample to conform frame count, fps and size."
_VIDEO_SUFFIXES = {".mp4", ".mov", ".mkv", ".avi", ".webm"}


def prediction_path(pred_dir: Path, clip_id: str) -> Path:
    """``pred_dir/<clip_id>.mp4``; a clip id that could leave ``pred_dir`` (``../x``) is refused."""
    return Path(pred_dir) / f"{check_clip_id(clip_id)}{PREDICTION_SUFFIX}"


def write_prediction(pred_dir: Path, clip_id: str, video: np.ndarray, spec: ClipSpec = PROTOCOL) -> Path:
    """Write one prediction losslessly and atomically (a killed run never leaves half a file)."""
    return write_video(prediction_path(pred_dir, clip_id), video, fps=spec.fps, lossless=True)


def file_sha256(path: Path) -> str:
    """``sha256:<hex>`` of a file's bytes (what binds a verification or a study to the videos it saw)."""
    import hashlib

    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return "sha256:" + digest.hexdigest()


def prediction_hashes(pred_dir: Path, clip_ids: list[str]) -> dict[str, str]:
    """``{clip_id: sha256}`` of the prediction files of ``clip_ids``."""
    return {cid: file_sha256(prediction_path(pred_dir, cid)) for cid in clip_ids}


def finished_clips(pred_dir: Path) -> set[str]:
    """Clip ids with a complete prediction file (temporary files of an interrupted write do not count)."""
    pred_dir = Path(pred_dir)
    if not pred_dir.is_dir():
        return set()
    return {p.stem for p in pred_dir.glob(f"*{PREDICTION_SUFFIX}") if not p.name.startswith(".")}


def prediction_problem(path: Path, spec: ClipSpec = PROTOCOL) -> str | None:
    """Why the file at ``path`` is not a protocol clip (decoded in full), or None when it is one."""
    try:
        frames, timestamps = read_video(path)
    except VideoError as err:
        return err.reason
    if frames.shape != spec.clip_shape:
        return f"decodes to {frames.shape}, expected {spec.clip_shape}"
    if not _at_protocol_rate(timestamps, spec):
        return f"timestamps are not {spec.fps} fps"
    return None


def check_finished(pred_dir: Path, clip_ids: list[str], spec: ClipSpec = PROTOCOL) -> dict[str, str]:
    """``{clip_id: problem}`` for finished predictions that do not decode to the protocol (a truncated
    or foreign file); ``--resume`` moves those aside and generates them again."""
    done = finished_clips(pred_dir)
    problems = {}
    for clip_id in clip_ids:
        if clip_id in done:
            why = prediction_problem(prediction_path(pred_dir, clip_id), spec)
            if why is not None:
                problems[clip_id] = why
    return problems


def _at_protocol_rate(timestamps: np.ndarray, spec: ClipSpec) -> bool:
    t = np.asarray(timestamps, dtype=np.float64) - timestamps[0]
    return bool(np.allclose(t, np.arange(len(t)) / spec.fps, atol=0.25 / spec.fps))


def check_predictions(
    pred_dir: Path, clip_ids: list[str], spec: ClipSpec = PROTOCOL, resample: bool = False,
    split_ids: list[str] | None = None,
) -> None:
    """Raise `PredictionError` listing every way the folder differs from the split's clip ids.

    ``clip_ids`` must all be present and well-formed; files of other ``split_ids`` (another rank's
    shard) are allowed, anything else is extra.
    """
    pred_dir = Path(pred_dir)
    if not pred_dir.is_dir():
        raise PredictionError(pred_dir, ["the predictions folder does not exist"])
    by_stem: dict[str, list[str]] = defaultdict(list)
    for p in sorted(pred_dir.iterdir()):
        if p.is_file() and p.suffix.lower() in _VIDEO_SUFFIXES and not p.name.startswith("."):
            by_stem[p.stem.lower()].append(p.name)
    problems: list[str] = []
    fixable = False  # a problem --resample can repair (length, rate, size of a decodable file)
    wanted = {c.lower(): c for c in clip_ids}
    known = wanted | {c.lower(): c for c in split_ids or ()}
    for stem, names in sorted(by_stem.items()):
        if len(names) > 1:
            problems.append(f"duplicate clip id {stem}: {', '.join(names)}")
        elif stem in known and names[0] != f"{known[stem]}{PREDICTION_SUFFIX}":
            problems.append(f"{names[0]}: expected the name {known[stem]}{PREDICTION_SUFFIX}")
    missing = [c for c in clip_ids if c.lower() not in by_stem]
    extra = sorted(names[0] for stem, names in by_stem.items() if stem not in known)
    if missing:
        problems.append(f"{len(missing)} missing: {', '.join(missing[:10])}{' ...' if len(missing) > 10 else ''}")
    if extra:
        hints = []  # a misnamed file is usually a missing clip's: say which
        for name in extra[:3]:
            near = near_names(Path(name).stem, missing, n=1)
            if near:
                hints.append(f"{name}: did you mean {near[0]}{PREDICTION_SUFFIX}?")
        problems.append(f"{len(extra)} not in the split: {', '.join(extra[:10])}{' ...' if len(extra) > 10 else ''}"
                        + (f" ({'; '.join(hints)})" if hints else ""))
    for clip_id in clip_ids:
        path = prediction_path(pred_dir, clip_id)
        if not path.is_file():
            continue
        try:
            info = probe_video(path)
        except VideoError as err:
            problems.append(str(err))
            continue
        if resample:  # the protocol's own rule on the probed frame count and rate (what conforming will apply)
            try:
                clip_starts(np.arange(info.num_frames) / info.fps if info.fps else np.zeros(1), spec, max_clips=1,
                            source=path)
            except TooShortError as err:
                problems.append(f"{path.name}: {err.reason}")
            continue
        wrong = []
        if info.num_frames != spec.num_frames:
            wrong.append(f"{info.num_frames} frames (expected {spec.num_frames})")
        if round(info.fps, 3) != spec.fps:
            wrong.append(f"{info.fps:g} fps (expected {spec.fps})")
        if (info.width, info.height) != (spec.width, spec.height):
            wrong.append(f"{info.width}x{info.height} (expected {spec.width}x{spec.height})")
        if wrong:
            try:  # --resample can conform it only where its frames span the clip
                clip_starts(np.arange(info.num_frames) / info.fps if info.fps else np.zeros(1), spec, max_clips=1,
                            source=path)
                fixable = True
            except TooShortError as err:
                wrong.append(f"and --resample cannot conform it: {err.reason}")
            problems.append(f"{path.name}: {', '.join(wrong)}")
    if problems:
        raise PredictionError(pred_dir, problems, hint=RESAMPLE_HINT if fixable else None)


def load_prediction(pred_dir: Path, clip_id: str, spec: ClipSpec = PROTOCOL, resample: bool = False,
                    threads: int | None = None) -> np.ndarray:
    """One prediction as (T, H, W, 3) uint8 RGB, conformed to the protocol when ``resample``."""
    path = prediction_path(pred_dir, clip_id)
    frames, timestamps = read_video(path, threads=threads)
    if frames.shape == spec.clip_shape and _at_protocol_rate(timestamps, spec):
        return frames
    if not resample:
        raise VideoError(path, f"shape {frames.shape}, expected {spec.clip_shape}; pass --resample to conform it")
    timestamps = timestamps - timestamps[0]
    try:
        start = clip_starts(timestamps, spec, max_clips=1, source=path)[0]
    except TooShortError as err:
        raise VideoError(path, f"cannot be resampled: {err.reason}") from err
    return conform_clip(frames, timestamps, start, spec)
