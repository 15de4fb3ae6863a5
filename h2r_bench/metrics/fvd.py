"""Fréchet Video Distance, the standard recipe (Unterthiner et al. 2018) on the Kinetics-400 I3D.

* **features**: every frame resized to 224 x 224 with bilinear interpolation (OpenCV ``INTER_LINEAR``
  on float32, ``torch`` ``bilinear, align_corners=False`` on accelerators: half-pixel centres, as
  ``jax.image.resize``; no anti-aliasing, as the original's TF1 ``tf.image.resize_bilinear``, whose
  legacy corner mapping differs by up to half a source pixel), scaled to [-1, 1] as
  ``2 * x / 255 - 1``, fed to :class:`~h2r_bench.metrics.i3d.InceptionI3d`; the feature is the 400-d
  logits averaged over time, returned as float64. Clips need >= 9 frames.
* **distance**: ``|mu_r - mu_f|^2 + tr(S_r + S_f - 2 sqrtm(S_r S_f))`` in float64 with
  ``scipy.linalg.sqrtm`` (real part). Covariances are the **unbiased sample covariance (N - 1)**,
  as in TF-GAN's ``frechet_classifier_distance``. Round-off below 0 is reported as 0.
* With fewer clips than feature dimensions (N <= 400) the covariance is rank-deficient and FVD is
  strongly biased by N: a :class:`~h2r_bench.errors.RankDeficientCovarianceWarning` is issued and
  every report carries the clip counts. FVD values are comparable only at equal N.
* **interval**: a seeded bootstrap over clips (the same resampled clip indices for real and fake,
  because clips are paired), the Fréchet distance recomputed from the features. A resample holds
  only ~63% distinct clips, and FVD's small-sample bias grows as N shrinks, so the bootstrap
  distribution sits *above* the point estimate (measured: 500 vs 500 Gaussian 400-d features, means
  0.1 apart: FVD 165.8, raw 200-resample percentile interval [268.7, 289.2], bootstrap mean 278.9).
  The reported interval is therefore the percentile interval **shifted by the bootstrap estimate of
  the bias** (``bootstrap_mean - value``), floored at 0; ``bootstrap_mean`` is reported beside it.
  Resamples use the exact identity ``tr sqrtm(S_a S_b) = ||X_a X_b^T||_* / sqrt((N_a-1)(N_b-1))``
  (``X`` the centred features, ``||.||_*`` the nuclear norm): the same distance without a 400 x 400
  ``sqrtm`` per resample (a test checks both forms agree).

:class:`~h2r_bench.metrics.metric_classes.FVD` (a ``torchmetrics.Metric`` whose state is the concatenated
features, so it syncs across processes with ``dist_reduce_fx="cat"``) and :func:`fvd` share :func:`fvd_report` /
:func:`frechet_distance`. This module is the functional layer: the ``Metric`` class imports it, never the
other way (torchmetrics' seam; ``from h2r_bench.metrics import FVD`` loads the class).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable

import cv2
import numpy as np
import torch
import torch.nn.functional as F

from h2r_bench.metrics.feature_cache import I3D_FEATURE_DIM, FeatureCache
# The distance and its interval live in `frechet` (numpy + scipy, no torch: `leaderboard validate` needs only them).
from h2r_bench.metrics.frechet import (  # noqa: F401  (re-exported: this module is FVD's public face)
    COVARIANCE, DEFAULT_FVD_BOOTSTRAP, FEATURE_VERSION, FVDReport, _check_features, _frechet,  # noqa: F401
    _frechet_nuclear, _warn_if_rank_deficient, frechet_distance, fvd_report)  # noqa: F401
from h2r_bench.metrics.i3d import INPUT_SIZE, MIN_FRAMES, InceptionI3d, load_kinetics_i3d

__all__ = [
    "COVARIANCE",
    "FVD",
    "FVDReport",
    "FeatureCache",
    "I3DFeatureExtractor",
    "frechet_distance",
    "fvd",
    "fvd_report",
]

FEATURE_DIM = I3D_FEATURE_DIM

Videos = torch.Tensor | np.ndarray


# --------------------------------------------------------------------------------------------------
# Features


def i3d_input(frames: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """uint8 ``(T, H, W, 3)`` -> float32 ``(T, 224, 224, 3)`` in [-1, 1]: bilinear resize, then ``2 x / 255 - 1``.

    OpenCV ``INTER_LINEAR`` on float32 frames (half-pixel centres, no anti-aliasing: the same map as
    ``torch`` ``bilinear, align_corners=False``; a test holds the two within 2e-4). numpy + OpenCV
    only, so the evaluator's prefetch thread prepares the next clip while the network runs. The
    ``(T, 224, 224, 3)`` layout *is* the network's ``channels_last_3d`` input: see :func:`as_network_input`.
    """
    t, h, w, _ = frames.shape
    out = np.empty((t, INPUT_SIZE, INPUT_SIZE, 3), np.float32) if out is None else out
    frame = np.empty((h, w, 3), np.float32)
    for i in range(t):
        frame[...] = frames[i]
        if (h, w) == (INPUT_SIZE, INPUT_SIZE):
            out[i] = frame
        else:
            cv2.resize(frame, (INPUT_SIZE, INPUT_SIZE), dst=out[i], interpolation=cv2.INTER_LINEAR)
    out *= np.float32(2.0 / 255.0)
    out -= np.float32(1.0)
    return out


def as_network_input(inputs: np.ndarray | torch.Tensor) -> torch.Tensor:
    """``(B, T, 224, 224, 3)`` float32 -> the ``(B, 3, T, 224, 224)`` ``channels_last_3d`` view (no copy)."""
    tensor = torch.from_numpy(inputs) if isinstance(inputs, np.ndarray) else inputs
    return tensor.permute(0, 4, 1, 2, 3)


def preprocess_videos(videos: torch.Tensor) -> torch.Tensor:
    """uint8 ``(B, T, H, W, 3)`` -> float32 ``(B, 3, T, 224, 224)`` in [-1, 1] (bilinear resize).

    CPU tensors go through :func:`i3d_input` (OpenCV); tensors on an accelerator are resized there by
    ``F.interpolate`` (``bilinear``, ``align_corners=False``: the same map).
    """
    b, t, h, w, _ = videos.shape
    if videos.device.type == "cpu":
        return as_network_input(np.stack([i3d_input(v) for v in videos.numpy()]))
    frames = videos.reshape(b * t, h, w, 3).permute(0, 3, 1, 2).to(torch.float32)
    if (h, w) != (INPUT_SIZE, INPUT_SIZE):
        frames = F.interpolate(frames, size=(INPUT_SIZE, INPUT_SIZE), mode="bilinear", align_corners=False)
    frames = frames * (2.0 / 255.0) - 1.0
    return frames.reshape(b, t, 3, INPUT_SIZE, INPUT_SIZE).permute(0, 2, 1, 3, 4).contiguous(
        memory_format=torch.channels_last_3d)


def _as_video_batch(videos: Videos, name: str = "videos") -> torch.Tensor:
    tensor = torch.from_numpy(np.ascontiguousarray(videos)) if isinstance(videos, np.ndarray) else videos
    if not isinstance(tensor, torch.Tensor):
        raise TypeError(f"{name} must be a torch.Tensor or numpy array, got {type(videos).__name__}")
    if tensor.ndim != 5 or tensor.shape[-1] != 3 or tensor.dtype != torch.uint8:
        raise ValueError(f"{name} must be uint8 (B, T, H, W, 3), got {tuple(tensor.shape)} {tensor.dtype}")
    if tensor.shape[1] < MIN_FRAMES:
        raise ValueError(f"{name} has {tensor.shape[1]} frames; the Kinetics I3D needs at least {MIN_FRAMES}")
    return tensor


class I3DFeatureExtractor:
    """Callable: uint8 videos ``(B, T, H, W, 3)`` (torch or numpy) -> ``(B, 400)`` float64 I3D features.

    ``batch_size`` clips go through the network at a time (1 keeps CPU memory lowest).
    """

    feature_version = FEATURE_VERSION
    feature_dim = FEATURE_DIM

    def __init__(self, model: InceptionI3d | None = None, device: str | torch.device = "cpu", batch_size: int = 1):
        self.device = torch.device(device)
        self.model = (model if model is not None else load_kinetics_i3d(self.device)).to(self.device)
        self.model = self.model.eval().to(memory_format=torch.channels_last_3d)
        self.batch_size = max(1, int(batch_size))

    @torch.inference_mode()
    def __call__(self, videos: Videos) -> np.ndarray:
        videos = _as_video_batch(videos)
        out = []
        for start in range(0, len(videos), self.batch_size):
            chunk = videos[start : start + self.batch_size]
            out.append(self.forward(preprocess_videos(chunk)))
        return np.concatenate(out) if out else np.zeros((0, self.feature_dim))

    @torch.inference_mode()
    def forward(self, x: torch.Tensor) -> np.ndarray:
        """Features ``(B, 400)`` float64 of network inputs ``(B, 3, T, 224, 224)`` (see :func:`as_network_input`),
        ``batch_size`` clips per forward (a clip's features then do not depend on what it was batched with)."""
        out = []
        for start in range(0, len(x), self.batch_size):
            chunk = x[start : start + self.batch_size].to(self.device, non_blocking=True)
            out.append(self.model(chunk.contiguous(memory_format=torch.channels_last_3d)).to("cpu", torch.float64))
        return torch.cat(out).numpy()


# --------------------------------------------------------------------------------------------------
# Functional forms (the torchmetrics class FVD lives in h2r_bench.metrics.metric_classes)


def extract_features(
    videos: Videos | Iterable[Videos], extractor: Callable[[Videos], np.ndarray]
) -> np.ndarray:
    """Features of a batch ``(N, T, H, W, 3)`` or of an iterable of clips ``(T, H, W, 3)`` (streamed)."""
    if isinstance(videos, (np.ndarray, torch.Tensor)) and videos.ndim == 5:
        return extractor(videos)
    rows = []
    for clip in videos:
        clip = clip[None] if clip.ndim == 4 else clip
        rows.append(extractor(clip))
    return np.concatenate(rows) if rows else np.zeros((0, FEATURE_DIM))


def fvd(
    real_videos: Videos | Iterable[Videos],
    fake_videos: Videos | Iterable[Videos],
    extractor: Callable[[Videos], np.ndarray] | None = None,
) -> float:
    """FVD between two sets of uint8 videos (arrays ``(N, T, H, W, 3)`` or iterables of clips)."""
    extractor = extractor or I3DFeatureExtractor()
    real = extract_features(real_videos, extractor)
    fake = extract_features(fake_videos, extractor)
    return fvd_report(real, fake, num_bootstrap=0).value
