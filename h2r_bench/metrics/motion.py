"""Motion fidelity without weights: dense optical flow of the generated clip against the reference clip.

A metric of pixels or of I3D features rewards a still frame in a mostly still scene (the first robot
frame repeated 41 times ranked first on the board by FVD and PSNR). These two compare *motion*:

* **flow** (:func:`clip_flow`): each frame converted to grey and area-resized to half the protocol
  frame (208 x 112); OpenCV's DIS optical flow (``DISOPTICAL_FLOW_PRESET_FAST``, part of
  opencv-python-headless, nothing downloaded) between consecutive frames, ``T - 1 = 40`` fields;
  each field is averaged over cells of ``CELL x CELL`` = 8 x 8 pixels of the half-size frame
  (16 x 16 protocol pixels), giving ``(40, 14, 26, 2)`` float32 vectors in half-size pixels per
  frame. Pooling keeps the comparison tolerant to a pixel of misplacement and to flow noise, and
  makes the reference's flow small enough to cache beside its I3D features.
* **dynamic degree** = ``(min(M_g, M_r) + eps) / (max(M_g, M_r) + eps)``, where ``M`` is a clip's
  mean cell-flow magnitude over time and cells and ``eps`` = 1e-3 px: 1 when the generated clip
  moves as much as the reference, 0 for a still video, below 1 for too much motion as well as for
  too little (a flickering or noisy video is not "dynamic" in the reference's sense).
* **motion similarity** = ``1 - sum |F_g - F_r| / sum (|F_g| + |F_r|)`` over the cells (and
  frames) where either flow exceeds ``MOVING`` = 0.1 px: a normalized end-point error on [0, 1],
  on flows **without the camera's own motion** (:func:`without_camera`: each field minus its median
  cell vector, what a moving head camera adds to every cell). It is 1 for the reference itself,
  exactly 0 for a still video (``F_g = 0``), near 0 for motion in the wrong direction or at the
  wrong time (a time-reversed or frame-shuffled reference) and for a video that only moves as the
  camera does, and barely moved by a one-pixel global shift. When neither clip moves anywhere it is 1.
  Without the compensation the head's motion dominated the egocentric flows (a grip target moved 2 to
  20 cm scored 0.818-0.823 against masquerade-gt-pose's 0.816 on sim-epic/seen); with it the order of
  the validity panel's entries agreed better with exec progress there (Kendall tau 0.52 / 0.55 ->
  0.64 / 0.65, h2r / hi2r) and the same on the fixed camera, whose median cell is still
  (``scripts/real_rule_candidates.py``, docs/metrics.md).

Both are per clip; the split's value is the mean over clips with the usual bootstrap interval.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

SCALE = 2  # flow at 1/2 of the protocol frame
CELL = 8  # pooled over 8 x 8 half-size pixels
MOVING = 0.1  # px per frame (half-size): a cell moves when either flow's magnitude exceeds this
EPS = 1e-3
FLOW_VERSION = "dis-fast-gray-half-cell8-v1"  # identity of the cached reference flows; bump on any change


def flow_shape(num_frames: int, height: int, width: int) -> tuple[int, int, int, int]:
    """Shape of :func:`clip_flow`'s output for a clip of this size."""
    h, w = height // SCALE, width // SCALE
    return (num_frames - 1, h // CELL, w // CELL, 2)


def _gray_small(frames: np.ndarray) -> np.ndarray:
    import cv2

    t, h, w, _ = frames.shape
    size = (w // SCALE, h // SCALE)
    out = np.empty((t, size[1], size[0]), np.uint8)
    for i in range(t):
        cv2.resize(cv2.cvtColor(frames[i], cv2.COLOR_RGB2GRAY), size, dst=out[i], interpolation=cv2.INTER_AREA)
    return out


def clip_flow(frames: np.ndarray) -> np.ndarray:
    """uint8 ``(T, H, W, 3)`` -> pooled flow ``(T - 1, H/16, W/16, 2)`` float32 (see the module docstring)."""
    import cv2

    frames = np.asarray(frames)
    if frames.ndim != 4 or frames.shape[-1] != 3 or frames.dtype != np.uint8 or len(frames) < 2:
        raise ValueError(f"clip_flow takes one uint8 clip (T >= 2, H, W, 3), got {frames.shape} {frames.dtype}")
    gray = _gray_small(frames)
    t, h, w = gray.shape
    ch, cw = h // CELL, w // CELL
    dis = cv2.DISOpticalFlow_create(cv2.DISOPTICAL_FLOW_PRESET_FAST)
    out = np.empty((t - 1, ch, cw, 2), np.float32)
    for i in range(t - 1):
        field = dis.calc(gray[i], gray[i + 1], None)[: ch * CELL, : cw * CELL]
        out[i] = field.reshape(ch, CELL, cw, CELL, 2).mean(axis=(1, 3))
    return out


def _check_pair(gen: np.ndarray, ref: np.ndarray) -> None:
    if gen.shape != ref.shape or gen.ndim != 4 or gen.shape[-1] != 2:
        raise ValueError(f"flows must have the same shape (T-1, h, w, 2), got {gen.shape} and {ref.shape}")


def dynamic_degree(gen: np.ndarray, ref: np.ndarray) -> float:
    """Ratio of the smaller to the larger mean flow magnitude of two pooled flows (1 = equal motion)."""
    _check_pair(gen, ref)
    mg = float(np.linalg.norm(gen, axis=-1).mean())
    mr = float(np.linalg.norm(ref, axis=-1).mean())
    return (min(mg, mr) + EPS) / (max(mg, mr) + EPS)


def without_camera(flow: np.ndarray) -> np.ndarray:
    """A pooled flow ``(T-1, h, w, 2)`` with each field's median cell vector taken away: the motion of the scene
    relative to the camera (a fixed camera's median cell is still, so its flow stays as it is)."""
    return flow - np.median(flow, axis=(1, 2), keepdims=True)


def motion_similarity(gen: np.ndarray, ref: np.ndarray) -> float:
    """``1 - sum|g - r| / sum(|g| + |r|)`` over the cells where either pooled flow moves, both flows without the
    camera's own motion (see the module docstring)."""
    _check_pair(gen, ref)
    gen, ref = without_camera(gen), without_camera(ref)
    g, r = np.linalg.norm(gen, axis=-1), np.linalg.norm(ref, axis=-1)
    moving = np.maximum(g, r) > MOVING
    if not moving.any():
        return 1.0
    diff = np.linalg.norm(gen - ref, axis=-1)[moving].sum(dtype=np.float64)
    total = (g[moving] + r[moving]).sum(dtype=np.float64)
    return float(np.clip(1.0 - diff / total, 0.0, 1.0))


def motion_metrics(gen_flow: np.ndarray, ref_flow: np.ndarray) -> dict[str, float]:
    """``{"dynamic_degree", "motion_similarity"}`` of two pooled flows."""
    return {"dynamic_degree": dynamic_degree(gen_flow, ref_flow),
            "motion_similarity": motion_similarity(gen_flow, ref_flow)}


class MotionScorer:
    """The evaluator's scorer of the ``motion`` group. The reference's pooled flow is cached beside its I3D
    features (``<feature cache>/<FLOW_VERSION>/<manifest hash>/<clip_id>.npy``), so a warm evaluation computes
    one flow per clip."""

    group = "motion"
    names = ("dynamic_degree", "motion_similarity")

    def __init__(self, split, cache_dir: Path | None = None):
        from h2r_bench.metrics.feature_cache import FeatureCache
        from h2r_bench.protocol import PROTOCOL

        self._shape = flow_shape(PROTOCOL.num_frames, PROTOCOL.height, PROTOCOL.width)
        self._cache = FeatureCache(cache_dir, FLOW_VERSION, int(np.prod(self._shape))) if cache_dir else None
        self._key = split.manifest_hash.replace(":", "-")

    @classmethod
    def from_config(cls, split, config) -> MotionScorer:
        return cls(split, config.cache_dir)  # the evaluator resolves its default

    def status(self) -> str | None:
        return None  # weight-free: available on every split

    def score(self, clip_id: str, pred: np.ndarray, ref: np.ndarray) -> dict[str, float]:
        cached = self._cache.get(self._key, clip_id) if self._cache is not None else None
        ref_flow = None if cached is None else cached.astype(np.float32).reshape(self._shape)
        if ref_flow is None:
            ref_flow = clip_flow(ref)
            if self._cache is not None:
                self._cache.put(self._key, clip_id, ref_flow.reshape(-1).astype(np.float64))
        return motion_metrics(clip_flow(pred), ref_flow)
