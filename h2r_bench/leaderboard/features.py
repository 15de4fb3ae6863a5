"""Per-clip I3D features in a submission and beside each manifest: a compact, pickle-free encoding.

    {"extractor": "i3d-kinetics400-bilinear224-v1", "dim": 400, "dtype": "float32",
     "encoding": "base64-float32-le", "clips": N, "data": "<base64 of N x 400 little-endian float32>"}

Rows are in the order of the submission's ``per_clip`` (or the manifest's ``clip_ids``). With the
features of both sides, ``validate`` recomputes FVD and its bootstrap interval, and recognises an
oracle (features equal to the reference) from the data.
"""

from __future__ import annotations

import base64
import binascii

import numpy as np

EXTRACTOR = "i3d-kinetics400-bilinear224-v1"  # h2r_bench.metrics.feature_cache.I3D_FEATURE_VERSION (torch-free here)
DIM = 400
ENCODING = "base64-float32-le"
# Features of equal clips agree to float32 rounding across machines; an oracle's are equal to this.
ORACLE_ATOL = 1e-3


def encode_features(features: np.ndarray) -> dict:
    array = np.ascontiguousarray(np.asarray(features, dtype="<f4"))
    if array.ndim != 2 or array.shape[1] != DIM or not np.all(np.isfinite(array)):
        raise ValueError(f"features must be finite ({'N'}, {DIM}), got {array.shape}")
    return {"extractor": EXTRACTOR, "dim": DIM, "dtype": "float32", "encoding": ENCODING, "clips": int(array.shape[0]),
            "data": base64.b64encode(array.tobytes()).decode("ascii")}


def decode_features(record: object, num_clips: int, where: str) -> tuple[np.ndarray | None, list[str]]:
    """``(features (num_clips, 400) float64, [])`` or ``(None, problems)``; never trusts the record's own counts."""
    if not isinstance(record, dict):
        return None, [f"{where}: missing; a submission carries each clip's I3D features (regenerate it with `h2r-bench run`)"]
    problems = []
    for key, want in (("extractor", EXTRACTOR), ("dim", DIM), ("dtype", "float32"), ("encoding", ENCODING),
                      ("clips", num_clips)):
        if record.get(key) != want or type(record.get(key)) is not type(want):
            problems.append(f"{where}.{key}: {record.get(key)!r}, expected {want!r}")
    data = record.get("data")
    if not isinstance(data, str) or len(data) != 4 * ((num_clips * DIM * 4 + 2) // 3):
        problems.append(f"{where}.data: must be the base64 of {num_clips} x {DIM} float32 values")
    if problems:
        return None, problems
    try:
        raw = base64.b64decode(data, validate=True)
    except (binascii.Error, ValueError):
        return None, [f"{where}.data: not valid base64"]
    array = np.frombuffer(raw, dtype="<f4").reshape(num_clips, DIM).astype(np.float64)
    if not np.all(np.isfinite(array)):
        return None, [f"{where}.data: holds NaN or infinite values"]
    return array, []
