"""On-disk cache of per-clip video features, keyed by split manifest hash and clip id.

Evaluating a second model on a split reuses the real (reference) clips' I3D features instead of
recomputing them. Layout (``.npy`` files written with ``allow_pickle=False``, never pickles)::

    <cache_dir>/
        <feature_version>/            e.g. i3d-kinetics400-bilinear224-v1
            <manifest_hash>/
                <clip_id>.npy         float64 (D,), clip ids percent-encoded when not filename-safe

Writes go to a temporary name first, then ``os.replace``. A file that cannot be read back as a
finite ``(D,)`` array is reported with a warning and treated as missing (it is recomputed).
"""

from __future__ import annotations

import os
import re
import warnings
from collections.abc import Callable, Iterable
from pathlib import Path
from urllib.parse import quote

import numpy as np

_SAFE_KEY = re.compile(r"^[A-Za-z0-9_.\-]+$")

# Identity of the default features: Kinetics-400 I3D logits averaged over time, frames resized bilinearly
# to 224 x 224 (see h2r_bench.metrics.fvd). Bump the version whenever the network or preprocessing changes.
# Kept at v1 through the OpenCV resize and the folded batch-norm: on 12 sim-h2r/test references the features
# moved by at most 4.4e-5 (magnitudes up to 10), the size of float32 re-association (thread counts do as much).
I3D_FEATURE_VERSION = "i3d-kinetics400-bilinear224-v1"
I3D_FEATURE_DIM = 400


class FeatureCache:
    """Per-clip features under ``cache_dir / feature_version / manifest_hash / <clip_id>.npy``."""

    def __init__(
        self, cache_dir: str | Path, feature_version: str = I3D_FEATURE_VERSION, feature_dim: int = I3D_FEATURE_DIM
    ):
        self.cache_dir = Path(cache_dir)
        self.feature_version = feature_version
        self.feature_dim = feature_dim
        _check_key("feature_version", self.feature_version)

    def path(self, manifest_hash: str, clip_id: str) -> Path:
        """File that holds (or would hold) the features of ``clip_id`` in the split ``manifest_hash``."""
        _check_key("manifest_hash", manifest_hash)
        if not isinstance(clip_id, str) or not clip_id:
            raise ValueError(f"clip_id must be a non-empty string, got {clip_id!r}")
        name = quote(clip_id, safe="") if not _SAFE_KEY.match(clip_id) or clip_id.startswith(".") else clip_id
        return self.cache_dir / self.feature_version / manifest_hash / f"{name}.npy"

    def get(self, manifest_hash: str, clip_id: str) -> np.ndarray | None:
        """Cached features ``(D,)`` float64, or ``None`` when absent or unreadable."""
        path = self.path(manifest_hash, clip_id)
        if not path.is_file():
            return None
        try:
            value = np.load(path, allow_pickle=False)
        except (OSError, ValueError) as err:
            warnings.warn(f"{path}: unreadable cached features ({err}); they will be recomputed", stacklevel=2)
            return None
        if value.shape != (self.feature_dim,) or value.dtype != np.float64 or not np.all(np.isfinite(value)):
            warnings.warn(
                f"{path}: cached features are {value.shape} {value.dtype}, expected finite ({self.feature_dim},) "
                "float64; they will be recomputed",
                stacklevel=2,
            )
            return None
        return value

    def put(self, manifest_hash: str, clip_id: str, features: np.ndarray) -> Path:
        """Store ``features`` ``(D,)`` for ``clip_id`` atomically; returns the file written."""
        features = np.asarray(features, dtype=np.float64)
        if features.shape != (self.feature_dim,) or not np.all(np.isfinite(features)):
            raise ValueError(
                f"FeatureCache.put({clip_id!r}): features must be finite ({self.feature_dim},), got {features.shape}"
            )
        path = self.path(manifest_hash, clip_id)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{path.stem}.tmp-{os.getpid()}.npy")
        try:
            np.save(tmp, features, allow_pickle=False)
            os.replace(tmp, path)
        finally:
            tmp.unlink(missing_ok=True)
        return path

    def missing(self, manifest_hash: str, clip_ids: Iterable[str]) -> list[str]:
        """Clip ids whose features are not (readably) cached."""
        return [cid for cid in clip_ids if self.get(manifest_hash, cid) is None]

    def load(self, manifest_hash: str, clip_ids: Iterable[str]) -> np.ndarray:
        """``(N, D)`` features of ``clip_ids`` in order; :class:`KeyError` names the clips not cached."""
        clip_ids = list(clip_ids)
        rows = [self.get(manifest_hash, cid) for cid in clip_ids]
        absent = [cid for cid, row in zip(clip_ids, rows) if row is None]
        if absent:
            shown = ", ".join(absent[:5]) + (" ..." if len(absent) > 5 else "")
            raise KeyError(
                f"{len(absent)} of {len(clip_ids)} clips have no cached features under "
                f"{self.cache_dir / self.feature_version / manifest_hash}: {shown}. Use features_for() to fill them."
            )
        return np.stack(rows) if rows else np.zeros((0, self.feature_dim))

    def features_for(
        self, manifest_hash: str, clip_ids: Iterable[str], compute: Callable[[str], np.ndarray]
    ) -> np.ndarray:
        """``(N, D)`` features of ``clip_ids``: cached ones read, the others ``compute(clip_id)``-d and stored.

        ``compute`` is called once per missing clip, so only one clip's video needs to be in memory.
        """
        rows = []
        for cid in clip_ids:
            row = self.get(manifest_hash, cid)
            if row is None:
                row = np.asarray(compute(cid), dtype=np.float64).reshape(-1)
                self.put(manifest_hash, cid, row)
            rows.append(row)
        return np.stack(rows) if rows else np.zeros((0, self.feature_dim))


def _check_key(name: str, value: str) -> None:
    if not isinstance(value, str) or not _SAFE_KEY.match(value) or value in (".", ".."):
        raise ValueError(f"{name} must be a non-empty string of letters, digits, '_', '-', '.'; got {value!r}")
