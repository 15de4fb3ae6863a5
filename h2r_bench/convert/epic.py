"""Convert EPIC-KITCHENS-100 action segments into human-only protocol clips: ``train``, ``seen``, ``unseen``.

Layout read: ``EPIC_ROOT/PXX/videos/PXX_YY.MP4`` (50 or 60 FPS) and the annotation CSV
(``EPIC_100_train.csv``: ``narration_id``, ``participant_id``, ``video_id``, ``start_timestamp``,
``stop_timestamp`` as ``HH:MM:SS.ss``, ``narration``). Each segment gives protocol clips whose frame
k is the source frame nearest to ``start + k/8`` s (``h2r_bench.protocol``: ties to the earlier
frame, resize to cover 416 x 224, centre crop); a long segment gives as many non-overlapping clips
as fit, spread at equal intervals. A segment shorter than one clip (5.0 s) is a counted skip, or
with ``pad`` a clip window centred on it where the video allows. The narration is the task text,
the participant the kitchen.

With ``fields`` (a folder of EPIC-Fields JSONs, ``DIR/<video_id>.json``) each clip's
``meta["calibration"]`` holds the EPIC-Fields camera brought to the protocol frame and its per-frame
poses (``h2r_bench.convert.epic_fields`` documents the format and the conversion); a video without
a JSON gets the documented default field of view, recorded as such and counted in the report.

Splits by kitchen (seeded): ``unseen`` = whole kitchens never in train, ``seen`` = test clips of
kitchens also in train (drawn by whole segments, so no segment straddles seen and train), ``train``
= the rest. Every input is checked before anything is written, and the three splits are written
under a temporary folder and moved into place together: bad input never leaves a partial split.
"""

from __future__ import annotations

import csv
import os
import re
import shutil
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from h2r_bench.dataset.record import PairedClip
from h2r_bench.errors import SourceError
from h2r_bench.protocol import PROTOCOL, ClipSpec, clip_starts, resize_cover_crop

REQUIRED_COLUMNS = ("narration_id", "participant_id", "video_id", "start_timestamp", "stop_timestamp", "narration")
SPLITS = ("train", "seen", "unseen")
_TIMESTAMP = re.compile(r"^(\d{1,2}):([0-5]\d):([0-5]\d(?:\.\d+)?)$")
RULE_SEGMENT = "segment: clips cut inside each action segment (frame k = nearest source frame to start + k/8 s)"
RULE_PAD = "pad: a segment shorter than a clip gets a clip window centred on it (where the video allows)"


@dataclass(frozen=True)
class Segment:
    narration_id: str
    kitchen: str
    video_id: str
    start: float
    stop: float
    narration: str
    line: int


@dataclass
class EpicReport:
    segments: int = 0
    clips: dict[str, int] = field(default_factory=dict)
    kitchens: dict[str, list[str]] = field(default_factory=dict)
    skipped_short: list[str] = field(default_factory=list)
    padded: list[str] = field(default_factory=list)
    rule: str = RULE_SEGMENT
    fields_missing: list[str] = field(default_factory=list)  # videos without an EPIC-Fields JSON (default FOV)
    fields_interpolated: int = 0  # protocol frames whose pose was interpolated
    fields_poses_dropped: list[str] = field(default_factory=list)  # clip ids that kept only the intrinsics


def parse_timestamp(text: str, where: str) -> float:
    """``HH:MM:SS.ss`` -> seconds; anything else raises :class:`SourceError` naming ``where``."""
    match = _TIMESTAMP.match(text.strip()) if isinstance(text, str) else None
    if not match:
        raise SourceError(where, f"timestamp {text!r} is not HH:MM:SS.ss")
    hours, minutes, seconds = match.groups()
    return int(hours) * 3600 + int(minutes) * 60 + float(seconds)


def read_annotations(path: Path) -> list[Segment]:
    path = Path(path)
    if not path.is_file():
        raise SourceError(path, "annotation CSV does not exist (EPIC_100_train.csv from epic-kitchens-100-annotations)")
    with path.open(newline="") as f:
        reader = csv.DictReader(f)
        missing = [c for c in REQUIRED_COLUMNS if c not in (reader.fieldnames or [])]
        if missing:
            raise SourceError(path, f"missing column(s) {', '.join(missing)}; has {', '.join(reader.fieldnames or [])}")
        segments = []
        for n, row in enumerate(reader, start=2):
            where = f"{path}:{n}"
            start = parse_timestamp(row["start_timestamp"], where)
            stop = parse_timestamp(row["stop_timestamp"], where)
            if stop <= start:
                raise SourceError(where, f"stop_timestamp {row['stop_timestamp']} is not after start_timestamp {row['start_timestamp']}")
            if not re.fullmatch(r"P\d{2,3}", row["participant_id"] or "") or not re.fullmatch(r"P\d{2,3}_\d{2,3}", row["video_id"] or ""):
                raise SourceError(where, f"participant_id {row['participant_id']!r} / video_id {row['video_id']!r} are not PXX / PXX_YY")
            segments.append(Segment(row["narration_id"], row["participant_id"], row["video_id"], start, stop,
                                    (row["narration"] or "").strip(), n))
    if not segments:
        raise SourceError(path, "holds no action segments")
    return segments


def video_path(src: Path, seg: Segment) -> Path:
    folder = Path(src) / seg.kitchen / "videos"
    for suffix in (".MP4", ".mp4"):
        if (folder / f"{seg.video_id}{suffix}").is_file():
            return folder / f"{seg.video_id}{suffix}"
    return folder / f"{seg.video_id}.MP4"


def plan_windows(seg: Segment, duration: float, pad: bool, spec: ClipSpec = PROTOCOL) -> tuple[list[float], str]:
    """Clip start times inside a segment (or the padded window); ``[]`` with a reason when it yields none."""
    stop = min(seg.stop, duration)
    if stop - seg.start >= spec.span_s:
        times = np.arange(seg.start, stop + 1e-9, 1.0 / 64)  # a dense grid: the count rule is the protocol's
        return clip_starts(times, spec), ""
    if not pad:
        return [], f"{seg.narration_id}: segment lasts {seg.stop - seg.start:.2f} s, a clip needs {spec.span_s:.2f} s"
    if duration < spec.span_s:
        return [], f"{seg.narration_id}: video lasts {duration:.2f} s, shorter than one clip"
    centre = 0.5 * (seg.start + seg.stop)
    return [float(np.clip(centre - 0.5 * spec.span_s, 0.0, duration - spec.span_s))], "padded"


def pick_frames(frames: Iterator[tuple[float, np.ndarray]], times: np.ndarray, period: float, where: Path,
                spec: ClipSpec = PROTOCOL, picked: list[float] | None = None) -> np.ndarray:
    """The source frame nearest to each of ``times`` (ties: earlier), conformed, from one forward pass.

    ``picked``, when given, receives the source timestamp of each chosen frame.
    """
    out: list[np.ndarray | None] = [None] * len(times)
    chosen: list[float] = [0.0] * len(times)
    prev: tuple[float, np.ndarray] | None = None
    i = 0
    for t, frame in frames:
        while i < len(times) and t > times[i] + 1e-9:
            if prev is not None and abs(times[i] - prev[0]) <= abs(t - times[i]) + 1e-9:
                out[i], chosen[i] = resize_cover_crop(prev[1], spec.width, spec.height), prev[0]
            else:
                out[i], chosen[i] = resize_cover_crop(frame, spec.width, spec.height), t
            i += 1
        if i == len(times):
            break
        prev = (t, frame)
    while i < len(times):  # past the last decoded frame: allowed by half a source frame, as the protocol does
        if prev is None or times[i] - prev[0] > 0.5 * period + 1e-9:
            raise SourceError(where, f"ends before {times[i]:.3f} s, which a clip needs")
        out[i], chosen[i] = resize_cover_crop(prev[1], spec.width, spec.height), prev[0]
        i += 1
    if picked is not None:
        picked[:] = chosen
    return np.stack(out)


def assign_splits(planned: list[tuple[Segment, float]], test_clips: int, seed: int) -> dict[str, list[tuple[Segment, float]]]:
    """Kitchens drawn by ``seed`` for unseen; seen drawn by whole segments from the other kitchens."""
    rng = np.random.default_rng(seed)
    kitchens = sorted({seg.kitchen for seg, _ in planned})
    if len(kitchens) < 2:
        raise SourceError("--annotations", f"needs at least 2 kitchens to hold some out as unseen, got {kitchens}")
    per_kitchen = {k: [p for p in planned if p[0].kitchen == k] for k in kitchens}
    order = [kitchens[i] for i in rng.permutation(len(kitchens))]
    unseen_k: list[str] = []
    for k in order[:-1]:  # at least one kitchen stays for train
        unseen_k.append(k)
        if sum(len(per_kitchen[x]) for x in unseen_k) >= test_clips:
            break
    unseen_pool = [p for k in sorted(unseen_k) for p in per_kitchen[k]]
    unseen = [unseen_pool[i] for i in sorted(rng.permutation(len(unseen_pool))[:test_clips])]
    rest = [p for p in planned if p[0].kitchen not in unseen_k]
    segments = sorted({p[0].narration_id for p in rest})
    kitchen_of = {p[0].narration_id: p[0].kitchen for p in rest}
    left = {k: len({n for n in segments if kitchen_of[n] == k}) for k in set(kitchen_of.values())}
    seen_ids: set[str] = set()
    count = 0
    for i in rng.permutation(len(segments)):
        if count >= test_clips:
            break
        seg_id = segments[i]
        if left[kitchen_of[seg_id]] <= 1:  # the kitchen must keep a segment in train to count as seen
            continue
        left[kitchen_of[seg_id]] -= 1
        seen_ids.add(seg_id)
        count += sum(1 for p in rest if p[0].narration_id == seg_id)
    seen = [p for p in rest if p[0].narration_id in seen_ids][:test_clips]
    train = [p for p in rest if p[0].narration_id not in seen_ids]
    if not seen:
        raise SourceError("--annotations", "no kitchen outside unseen has two segments, so none can give seen clips "
                          "and keep one in train; add segments or kitchens")
    return {"train": train, "seen": seen, "unseen": unseen}


def clip_id_of(seg: Segment, start: float) -> str:
    return f"epic-{seg.narration_id}-{int(round(start * 100)):07d}".replace("_", "-")


def _calibration(fields_dir: Path | None, cameras: dict[str, Any], seg: Segment, clip_id: str, info: Any,
                 picked: list[float], report: EpicReport, spec: ClipSpec) -> dict[str, Any]:
    """``meta`` entries of a clip's camera: nothing without ``--fields``, else EPIC-Fields or the default FOV."""
    from h2r_bench.convert.epic_fields import fallback_calibration, fields_calibration

    if fields_dir is None:
        return {}
    if cameras[seg.video_id] is None:
        calib, record = fallback_calibration(seg.video_id, fields_dir, spec)
    else:
        frames = [int(round(t * info.fps)) for t in picked]
        calib, record = fields_calibration(cameras[seg.video_id], frames, (info.width, info.height), info.fps, spec)
        report.fields_interpolated += len(record["interpolated_frames"])
        if "poses_dropped" in record:
            report.fields_poses_dropped.append(clip_id)
    return {"calibration": calib.to_dict(), "epic_fields": record}


def _clips(src: Path, items: list[tuple[Segment, float]], split: str, rule: str, spec: ClipSpec,
           fields_dir: Path | None = None, cameras: dict[str, Any] | None = None,
           report: EpicReport | None = None) -> Iterator[PairedClip]:
    from h2r_bench.video import RangeReader, probe_video

    for seg, start in items:
        path = video_path(src, seg)
        info = probe_video(path)
        period = 1.0 / max(info.fps, 1e-6)
        times = spec.frame_times(start)
        picked: list[float] = []
        with RangeReader(path) as reader:
            human = pick_frames(reader.frames_from(max(0.0, start - 1.0)), times, period, path, spec, picked)
        camera = _calibration(fields_dir, cameras or {}, seg, clip_id_of(seg, start), info, picked,
                              report or EpicReport(), spec)
        yield PairedClip(
            clip_id=clip_id_of(seg, start), task=seg.narration or "perform the task shown by the human", human=human,
            robot=None,
            meta={"source": "epic", "kitchen_id": seg.kitchen, "scene_id": seg.kitchen, "video_id": seg.video_id,
                  "narration_id": seg.narration_id, "clip_start_s": round(start, 6), "segment_start_s": seg.start,
                  "segment_stop_s": seg.stop, "seen": {"seen": True, "unseen": False}.get(split),
                  "source_fps": round(1.0 / period, 3), "rule": rule, "human_only": True, **camera},
        )


def convert_epic(src: Path, annotations: Path, out: Path, *, test_clips: int = 100, seed: int = 0, pad: bool = False,
                 overwrite: bool = False, spec: ClipSpec = PROTOCOL, progress: bool = True,
                 fields: Path | None = None) -> EpicReport:
    """Write OUT/train, OUT/seen, OUT/unseen (human-only); returns counts and skips.

    ``fields``: a folder of EPIC-Fields JSONs (``<video_id>.json``), read and checked before anything is written.
    """
    from h2r_bench.convert.epic_fields import load_fields
    from h2r_bench.dataset.writer import write_paired_dataset
    from h2r_bench.video import probe_video

    from h2r_bench.atomic import clean_stale
    from h2r_bench.dataset.outputs import check_out, swap_into_place

    src, out = Path(src), Path(out)
    if test_clips < 1:
        raise SourceError("--test-clips", f"must be >= 1, got {test_clips}")
    for name in SPLITS:  # the writers' one guard: only a split is replaced, never a folder holding an input
        check_out(out / name, overwrite=overwrite, inputs=[src, annotations, fields])
    clean_stale(out)  # what a killed conversion left (.epic.tmp-PID)
    if fields is not None and not Path(fields).is_dir():
        raise SourceError(fields, "--fields must be a folder of EPIC-Fields JSONs (<video_id>.json)")
    segments = read_annotations(annotations)
    durations: dict[str, float] = {}
    cameras: dict[str, Any] = {}
    for seg in segments:  # every video checked before anything is written
        if seg.video_id not in durations:
            path = video_path(src, seg)
            if not path.is_file():
                raise SourceError(path, f"video of {seg.narration_id} (line {seg.line}) is missing")
            info = probe_video(path)
            if info.fps <= 0 or info.num_frames <= 0:
                raise SourceError(path, "cannot read its frame rate or frame count")
            durations[seg.video_id] = (info.num_frames - 1) / info.fps
            if fields is not None:  # a malformed JSON stops here, before any split is written
                json_path = Path(fields) / f"{seg.video_id}.json"
                cameras[seg.video_id] = load_fields(json_path) if json_path.is_file() else None
    report = EpicReport(segments=len(segments), rule=RULE_PAD if pad else RULE_SEGMENT,
                        fields_missing=sorted(v for v, c in cameras.items() if c is None))
    planned = []
    for seg in segments:
        starts, why = plan_windows(seg, durations[seg.video_id], pad, spec)
        if not starts:
            report.skipped_short.append(why)
        if why == "padded":
            report.padded.append(seg.narration_id)
        planned += [(seg, s) for s in starts]
    if not planned:
        raise SourceError(annotations, f"no segment yields a clip ({len(report.skipped_short)} too short; try --pad)")
    splits = assign_splits(planned, test_clips, seed)
    tmp = out / f".epic.tmp-{os.getpid()}"  # the pattern clean_stale sweeps once this process is gone
    shutil.rmtree(tmp, ignore_errors=True)
    try:
        for name in SPLITS:
            items = splits[name]
            kitchens = sorted({s.kitchen for s, _ in items})
            report.clips[name], report.kitchens[name] = len(items), kitchens
            extra: dict[str, Any] = {"rule": report.rule, "seed": seed, "test_clips": test_clips, "kitchens": kitchens,
                                     "skipped_short": len(report.skipped_short), "padded": len(report.padded),
                                     "human_only": True, "annotations": str(annotations),
                                     "calibration": ("epic-fields" if fields is not None else "none (models use the "
                                                     "documented default field of view)"),
                                     "fields": str(fields) if fields is not None else None,
                                     "fields_missing": report.fields_missing}
            write_paired_dataset(tmp / name, _clips(src, items, name, report.rule, spec, fields, cameras, report), repo_id=f"h2r-bench/epic-human-{name}",
                                 split=f"epic-human/{name}", source="epic", progress=progress, expected=len(items),
                                 extra_info=extra)
        for name in SPLITS:
            swap_into_place(tmp / name, out / name)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return report
