"""Paired-data synthesis: human videos -> Masquerade robot videos -> a paired LeRobot split, with QC.

Sources: a folder of human videos (each gives its first protocol clip; a caption ``<stem>.txt``
beside a video is its task text; one ``cam.json`` for the folder) or a split (human-only, e.g.
``data convert epic`` output, or paired: its robot video is replaced). Every clip gets a QC contact
sheet (human | synthesized at four frames, the failure counts in the file name's JSON row) and a
row of ``review.json``: ``accept`` is proposed from the failure counts, for a person to overrule;
``--accept review.json`` then writes only the clips marked accepted. Under ``torchrun`` rank r
takes every ``world_size``-th clip and writes its own split ``<out>.shard-<r>-of-<w>``.
"""

from __future__ import annotations

import os
import re
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from h2r_bench.atomic import write_json_atomic
from h2r_bench.calibration import Calibration
from h2r_bench.dataset.record import PairedClip
from h2r_bench.errors import SourceError
from h2r_bench.protocol import PROTOCOL

REVIEW_FILE = "review.json"
ACCEPTED_FILE = "review.accepted.json"  # what an --accept run writes: the reviewer's file stays as edited
# A clip is proposed for rejection when more than this share of its frames failed at some stage.
REJECT_SHARE = 0.25
SHEET_FRAMES = (0, 13, 27, 40)


@dataclass
class HumanClip:
    clip_id: str
    task: str
    human: np.ndarray
    calibration: Calibration | None
    meta: dict[str, Any]
    privileged: dict[str, Any] | None = None


def folder_sources(folder: Path, camera: Calibration | None, default_task: str = "perform the task shown by the human") -> Iterator[HumanClip]:
    from h2r_bench.convert.folders import VIDEO_SUFFIXES, _listing
    from h2r_bench.protocol import clip_starts, conform_clip
    from h2r_bench.video import read_video

    calib = camera.to_protocol() if camera is not None else None
    problems: list[str] = []
    files = _listing(folder, VIDEO_SUFFIXES, "human video", problems)  # {stem: path}, sorted by name
    if problems:
        raise SourceError(folder, "; ".join(problems))
    for path in files.values():
        frames, stamps = read_video(path)
        stamps = stamps - stamps[0]
        start = clip_starts(stamps, PROTOCOL, max_clips=1, source=path)[0]
        caption = path.with_suffix(".txt")
        task = caption.read_text().strip() if caption.is_file() else ""
        clip_id = re.sub(r"[^A-Za-z0-9._-]+", "-", path.stem).strip(".-") or "clip"
        yield HumanClip(clip_id, task or default_task, conform_clip(frames, stamps, start), calib,
                        {"source": "synth", "human_file": str(path)})


def split_sources(root: Path, with_labels: bool, camera: Calibration | None) -> Iterator[HumanClip]:
    from h2r_bench.calibration import clip_calibration
    from h2r_bench.dataset.loader import PairedClipDataset, _labels_of

    dataset = PairedClipDataset(root, with_labels=with_labels)
    for clip_id in dataset.clip_ids:
        clip = dataset.clip(clip_id)
        calib = camera.to_protocol() if camera is not None else clip_calibration(clip.meta, clip.extras)
        meta = {**clip.meta, "synth_source_split": str(root)}
        yield HumanClip(clip_id, clip.task, clip.human, calib, meta, _labels_of(clip) if with_labels else None)


def review_row(clip_id: str, diag: dict[str, Any], sheet: str) -> dict[str, Any]:
    """The proposed verdict of one clip, with the reasons a person would check."""
    frames = max(int(diag.get("frames", PROTOCOL.num_frames)), 1)
    reasons = []
    if diag.get("no_hand_in_clip"):
        reasons.append("no hand found in the clip")
    for key in ("frames_without_hand", "frames_held", "frames_out_of_reach", "frames_tracking_error", "frames_arms_colliding"):
        if diag.get(key, 0) > REJECT_SHARE * frames:
            reasons.append(f"{key} {diag[key]}/{frames}")
    masked = max(int(diag.get("inpaint_masked_px", 0)), 1)
    if diag.get("inpaint_residue_px", 0) > REJECT_SHARE * masked:
        reasons.append(f"inpainting residue {diag['inpaint_residue_px'] / masked:.0%} of the erased pixels")
    return {"clip_id": clip_id, "accept": not reasons, "reasons": reasons, "sheet": sheet, "diagnostics": diag}


def contact_sheet(human: np.ndarray, robot: np.ndarray, path: Path) -> None:
    """Rows: human, synthesized; columns: four frames."""
    import cv2

    rows = [np.concatenate([v[t] for t in SHEET_FRAMES], axis=1) for v in (human, robot)]
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.tmp-{os.getpid()}.png")
    cv2.imwrite(str(tmp), np.concatenate(rows, axis=0)[..., ::-1])
    os.replace(tmp, path)


def load_accept_list(path: Path) -> set[str]:
    """Accepted clip ids from a review file (rows with ``accept: true``) or a JSON list of ids."""
    import json

    path = Path(path)
    if not path.is_file():
        raise SourceError(path, "accept list does not exist (pass the review.json written by a first `synth` run)")
    try:
        raw = json.loads(path.read_text())
    except json.JSONDecodeError as err:
        raise SourceError(path, f"not valid JSON ({err})") from err
    rows = raw.get("clips") if isinstance(raw, dict) else raw
    if not isinstance(rows, list):
        raise SourceError(path, "expected {'clips': [{clip_id, accept}, ...]} or a list of clip ids")
    ids = set()
    for row in rows:
        if isinstance(row, str):
            ids.add(row)
        elif isinstance(row, dict) and "clip_id" in row:
            if row.get("accept") is True:
                ids.add(str(row["clip_id"]))
        else:
            raise SourceError(path, f"cannot read the row {row!r}: give clip ids or {{clip_id, accept}} objects")
    return ids


def synthesize(sources: Iterator[HumanClip], pipeline, qc_dir: Path, review: list[dict[str, Any]],
               accept: set[str] | None = None, rank: int = 0, world_size: int = 1,
               limit: int | None = None) -> Iterator[PairedClip]:
    """Run the pipeline over this rank's clips, yielding paired clips; review rows go to ``review``."""
    from tqdm import tqdm

    picked = [s for s in sources if accept is None or s.clip_id in accept]
    if accept is not None:
        missing = accept - {s.clip_id for s in picked}
        if missing:
            raise SourceError(qc_dir, f"accept list names clips the source does not have: {', '.join(sorted(missing)[:10])}")
    picked = picked[:limit] if limit else picked
    for src in tqdm(picked[rank::world_size], desc="synthesizing robots", unit="clip", disable=rank != 0):
        out = pipeline(src.human, src.calibration, src.privileged)
        sheet = qc_dir / f"{src.clip_id}.png"
        contact_sheet(src.human, out.video, sheet)
        review.append(review_row(src.clip_id, out.diagnostics, sheet.name))
        extras = {"human_mask": out.hand_mask, "robot_mask": out.robot_mask}
        # per arm, (T, 8): tracked grip-site position, target quaternion wxyz, finger opening (arms vary per clip,
        # so this lives in the extras, not in a LeRobot feature every episode must have)
        extras.update({f"arm_state_{side}": state for side, state in out.states.items()})
        meta = {**src.meta, "source": "synth", "synth": out.diagnostics, "qc_sheet": sheet.name}
        if src.calibration is not None:
            meta["calibration"] = src.calibration.to_dict()
        meta.pop("success", None)  # the sim's success label is the sim robot's, not the synthesized one's
        yield PairedClip(src.clip_id, src.task, src.human, out.video, meta=meta, extras=extras)


def write_review(qc_dir: Path, review: list[dict[str, Any]], name: str = REVIEW_FILE) -> Path:
    return write_json_atomic(Path(qc_dir) / name, {"format": "h2r-bench.synth-review", "version": 1,
                                                  "reject_share": REJECT_SHARE, "clips": review})


def merge_reviews(qc_dirs: list[Path], out_qc: Path, clip_ids: list[str]) -> Path:
    """The shards' QC folders (``review.json`` + sheets) as one folder, rows in ``clip_ids``' order."""
    import json
    import shutil

    rows: dict[str, tuple[Path, dict[str, Any]]] = {}
    for qc in qc_dirs:
        path = Path(qc) / REVIEW_FILE
        try:
            review = json.loads(path.read_text())
            for row in review["clips"]:
                rows[row["clip_id"]] = (Path(qc), row)
        except (OSError, ValueError, KeyError, TypeError) as err:
            raise SourceError(path, f"cannot read the shard's review ({err})") from err
    missing = [c for c in clip_ids if c not in rows]
    if missing:
        raise SourceError(out_qc, f"the shards' reviews lack clip(s) {', '.join(missing[:10])}")
    out_qc = Path(out_qc)
    out_qc.mkdir(parents=True, exist_ok=True)
    for clip_id in clip_ids:
        qc, row = rows[clip_id]
        if (qc / row["sheet"]).is_file():
            shutil.copyfile(qc / row["sheet"], out_qc / row["sheet"])
    return write_review(out_qc, [rows[c][1] for c in clip_ids])
