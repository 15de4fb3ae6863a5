"""Content-hash cache of finished jobs, so a resumed or repeated run never pays for a clip twice.

The key is the SHA-256 of everything that decides the answer: endpoint, profile, prompt, mask mode
and the raw bytes of the human video, reference image and mask. An entry is the checked protocol
clip (lossless mp4) plus a JSON record of what the job cost::

    <cache>/<key[:2]>/<key>.mp4     the clip, already conformed to the protocol
    <cache>/<key[:2]>/<key>.json    {"cost", "latency_s", "job_id", "conformed"}

An entry that does not decode to a protocol clip, or whose record is not that object, is a miss: the
job runs again and overwrites it. :class:`JobLedger` keeps the id of every job submitted and not yet
finished (``<root>/jobs/<key>.json``), so a run interrupted while a job is queued (``job_timeout``,
Ctrl-C, a network failure) polls that job on ``--resume`` instead of ordering and paying for another.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

import numpy as np

from h2r_bench.atomic import write_json_atomic


def content_key(settings: dict[str, Any], *arrays: np.ndarray | None) -> str:
    h = hashlib.sha256(json.dumps(settings, sort_keys=True).encode())
    for a in arrays:
        if a is None:
            h.update(b"\0none")
            continue
        a = np.ascontiguousarray(a)
        h.update(f"\0{a.dtype.str}{a.shape}".encode())
        h.update(a.tobytes())
    return h.hexdigest()


class JobCache:
    def __init__(self, root: str | Path):
        self.root = Path(root)

    def _paths(self, key: str) -> tuple[Path, Path]:
        folder = self.root / key[:2]
        return folder / f"{key}.mp4", folder / f"{key}.json"

    def get(self, key: str) -> tuple[np.ndarray, dict[str, Any]] | None:
        from h2r_bench.errors import VideoError
        from h2r_bench.video import read_video

        from h2r_bench.protocol import PROTOCOL

        video, record = self._paths(key)
        if not (video.is_file() and record.is_file()):
            return None
        try:
            frames, _ = read_video(video, max_bytes=PROTOCOL.num_frames * PROTOCOL.width * PROTOCOL.height * 3)
            meta = json.loads(record.read_text(), parse_constant=_refuse)
        except (VideoError, ValueError, OSError):
            return None  # a damaged entry is a miss; the job runs again and overwrites it
        if frames.shape != PROTOCOL.clip_shape or not _good_record(meta):
            return None
        return frames, meta

    def put(self, key: str, frames: np.ndarray, record: dict[str, Any], fps: int) -> None:
        from h2r_bench.video import write_video

        video, meta = self._paths(key)
        write_video(video, frames, fps=fps, lossless=True)
        write_json_atomic(meta, record)


def _refuse(name: str):
    raise ValueError(f"{name} is not a JSON number")


def _good_record(meta: object) -> bool:
    import math

    if not isinstance(meta, dict):
        return False
    cost, latency = meta.get("cost"), meta.get("latency_s", 0.0)
    number = lambda x: isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) and x >= 0  # noqa: E731
    return (cost is None or number(cost)) and number(latency)


class JobLedger:
    """``<root>/jobs/<key[:2]>/<key>.json``: ``{"job_id"}`` of a submitted job whose result is not yet in hand."""

    def __init__(self, root: str | Path):
        self.root = Path(root) / "jobs"

    def _path(self, key: str) -> Path:
        return self.root / key[:2] / f"{key}.json"

    def get(self, key: str) -> str | None:
        from h2r_bench.baselines.edit_api.profiles import check_job_id
        from h2r_bench.errors import EditAPIError

        try:
            return check_job_id(json.loads(self._path(key).read_text())["job_id"])
        except (OSError, ValueError, KeyError, TypeError, EditAPIError):
            return None  # none, or damaged: the job is submitted (under the same idempotency key)

    def put(self, key: str, job_id: str) -> None:
        write_json_atomic(self._path(key), {"job_id": job_id})

    def drop(self, key: str) -> None:
        self._path(key).unlink(missing_ok=True)
