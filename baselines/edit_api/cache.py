"""Content-hash cache of finished jobs, so a resumed or repeated run never pays for a clip twice.

The key is the SHA-256 of everything that decides the answer: endpoint, profile, prompt, mask mode
and the raw bytes of the human video, reference image and mask. An entry is the checked protocol
clip (lossless mp4) plus a JSON record of what the job cost::

    <cache>/<key[:2]>/<key>.mp4     the clip, already conformed to the protocol
    <cache>/<key[:2]>/<key>.json    {"cost", "latency_s", "job_id", "conformed"}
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

        video, record = self._paths(key)
        if not (video.is_file() and record.is_file()):
            return None
        try:
            frames, _ = read_video(video)
            return frames, json.loads(record.read_text())
        except (VideoError, ValueError):
            return None  # a damaged entry is a miss; the job runs again and overwrites it

    def put(self, key: str, frames: np.ndarray, record: dict[str, Any], fps: int) -> None:
        from h2r_bench.video import write_video

        video, meta = self._paths(key)
        write_video(video, frames, fps=fps, lossless=True)
        write_json_atomic(meta, record)
