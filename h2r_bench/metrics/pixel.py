"""PSNR, SSIM and MSE between a generated clip and its reference, per frame, then per clip, then per split.

* Frames are compared on [0, 1] (``uint8 / 255``) with ``data_range = 1``.
* **MSE and PSNR are exact**: each frame's sum of squared differences is computed in integers
  (a histogram of ``|pred - ref|`` dotted with the squares 0..255^2, :func:`sse_frames`), so
  ``mse = sse / (255^2 * H * W * 3)`` carries a single rounding and ``psnr = 10 log10(1 / mse)``.
* **SSIM** is 2-D, frame by frame (never a 3-D volume): Gaussian window 11 x 11, sigma 1.5 (radius
  ``int(3.5 sigma + 0.5) = 5``), K1 0.01, K2 0.03, population covariances, averaged over the three
  RGB channels and over the pixels whose window lies inside the frame (the 5-pixel border is left
  out, as in Wang et al. 2004 and scikit-image). It is the separable filter (OpenCV ``sepFilter2D``,
  float64, reflect border) of the integer images ``x``, ``y``, ``x^2``, ``y^2``, ``xy`` in uint8 units
  with ``C1 = (0.01 * 255)^2``, ``C2 = (0.03 * 255)^2`` (SSIM is invariant to that scale), so it
  equals scikit-image's ``structural_similarity(ref / 255, pred / 255, channel_axis=-1,
  data_range=1.0, gaussian_weights=True, sigma=1.5, use_sample_covariance=False)`` to ~1e-14
  relative. Chosen by measurement (``benchmarks/bench_eval.py --ssim``): float32 variants (OpenCV,
  pytorch-msssim) miss 1e-6 relative through the ``E[x^2] - E[x]^2`` cancellation, torchmetrics'
  11 x 11 ``conv2d`` is ~10x slower. A frame identical to its reference scores exactly 1.
* **PSNR** of identical frames is infinite; it is capped at :data:`PSNR_CAP_DB` = 100 dB, which is the
  same as flooring each frame's MSE at ``1e-10``. So no value is ever ``inf`` and a ground-truth
  prediction scores exactly 100.
* A clip's value is the mean over its frames; a split's is the mean over its clips (the PSNR of a
  clip is the mean of its capped frame PSNRs, not the PSNR of its mean MSE).

Everything here is numpy + OpenCV, and OpenCV releases the GIL, so the evaluator runs it in a
prefetch thread beside the I3D forward. :func:`pixel_metrics` (one clip) and
:class:`~h2r_bench.metrics.metric_classes.PixelMetrics` (a torchmetrics ``Metric`` whose state is sums and a
clip count, ``dist_reduce_fx="sum"``, for use in training loops) share :func:`_pixel_update` /
:func:`_pixel_compute`. This module is the functional layer: the ``Metric`` class imports it, never the
other way (``from h2r_bench.metrics import PixelMetrics`` loads the class).
"""

from __future__ import annotations

import math

import cv2
import numpy as np

PSNR_CAP_DB = 100.0
MSE_FLOOR = 10.0 ** (-PSNR_CAP_DB / 10.0)  # 1e-10: the per-frame MSE at which PSNR reaches the cap
DATA_RANGE = 1.0
NAMES = ("psnr", "ssim", "mse")
_SSIM_SIGMA = 1.5
_SSIM_RADIUS = int(3.5 * _SSIM_SIGMA + 0.5)  # 5: scikit-image's (and torchmetrics') 11 x 11 window
_SSIM_KERNEL = cv2.getGaussianKernel(2 * _SSIM_RADIUS + 1, _SSIM_SIGMA, cv2.CV_64F)
_C1 = (0.01 * 255.0) ** 2  # K1, K2 in uint8 units
_C2 = (0.03 * 255.0) ** 2


def _as_clips(x, name: str) -> np.ndarray:
    array = x.numpy(force=True) if hasattr(x, "numpy") and not isinstance(x, np.ndarray) else np.asarray(x)
    if array.ndim == 4:
        array = array[None]
    if array.ndim != 5 or array.shape[-1] != 3 or array.dtype != np.uint8:
        raise ValueError(f"{name} must be uint8 (T, H, W, 3) or (B, T, H, W, 3), got {array.shape} {array.dtype}")
    return array


_SQUARES = np.arange(256, dtype=np.int64) ** 2


def sse_frames(pred: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """Per-frame sum of squared differences ``(T,)`` int64 of uint8 ``(T, H, W, 3)`` clips, exact.

    ``|pred - ref|`` (uint8, OpenCV ``absdiff``), its histogram, dotted with ``0^2 .. 255^2``: integers
    throughout (``cv2.norm(NORM_L2SQR)`` is not exact: it is off by ~1e-7 relative on some frames).
    """
    out = np.empty(len(pred), np.int64)
    for t in range(len(pred)):
        diff = cv2.absdiff(pred[t], ref[t])
        out[t] = np.bincount(diff.reshape(-1), minlength=256) @ _SQUARES
    return out


def _ssim_frame(x: np.ndarray, y: np.ndarray, buf: list[np.ndarray]) -> float:
    """SSIM of one uint8 ``(H, W, 3)`` frame pair over the window-valid pixels (``buf``: 8 work arrays)."""
    ux, uy, uxx, uyy, uxy, t1, t2, t3 = buf
    k, border = _SSIM_KERNEL, cv2.BORDER_REFLECT  # reflect = scipy.ndimage's "reflect"; only the crop is used
    x16, y16 = x.astype(np.uint16), y.astype(np.uint16)
    cv2.sepFilter2D(x, cv2.CV_64F, k, k, dst=ux, borderType=border)
    cv2.sepFilter2D(y, cv2.CV_64F, k, k, dst=uy, borderType=border)
    cv2.sepFilter2D(x16 * x16, cv2.CV_64F, k, k, dst=uxx, borderType=border)  # 255^2 fits uint16
    cv2.sepFilter2D(y16 * y16, cv2.CV_64F, k, k, dst=uyy, borderType=border)
    cv2.sepFilter2D(x16 * y16, cv2.CV_64F, k, k, dst=uxy, borderType=border)
    # S = (2 ux uy + C1)(2 vxy + C2) / ((ux^2 + uy^2 + C1)(vx + vy + C2)), in place (no temporaries)
    np.multiply(ux, uy, out=t1)
    np.multiply(ux, ux, out=t2)
    np.multiply(uy, uy, out=t3)
    t2 += t3  # ux^2 + uy^2
    uxy -= t1
    uxy *= 2.0
    uxy += _C2  # 2 vxy + C2
    t1 *= 2.0
    t1 += _C1  # 2 ux uy + C1
    uxx += uyy
    uxx -= t2
    uxx += _C2  # vx + vy + C2
    t2 += _C1
    t1 *= uxy
    t2 *= uxx
    t1 /= t2
    r = _SSIM_RADIUS
    return float(t1[r:-r, r:-r].mean(dtype=np.float64))


def ssim_frames(pred: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """Per-frame SSIM ``(T,)`` float64 of uint8 ``(T, H, W, 3)`` clips (see the module docstring)."""
    h, w = pred.shape[1:3]
    if min(h, w) <= 2 * _SSIM_RADIUS:
        raise ValueError(f"SSIM needs frames larger than {2 * _SSIM_RADIUS} x {2 * _SSIM_RADIUS}, got {(h, w)}")
    buf = [np.empty((h, w, 3), np.float64) for _ in range(8)]
    out = np.empty(len(pred), np.float64)
    for t in range(len(pred)):
        x, y = np.ascontiguousarray(pred[t]), np.ascontiguousarray(ref[t])
        out[t] = 1.0 if np.array_equal(x, y) else _ssim_frame(x, y, buf)  # SSIM(x, x) = 1 by definition
    return out


def frame_metrics(pred, ref) -> dict[str, np.ndarray]:
    """Per-frame ``psnr`` (capped), ``ssim``, ``mse`` (each ``(T,)`` float64) of one clip ``(T, H, W, 3)`` uint8."""
    pred, ref = _as_clips(pred, "pred")[0], _as_clips(ref, "ref")[0]
    if pred.shape != ref.shape:
        raise ValueError(f"pred {pred.shape} and ref {ref.shape} must have the same shape")
    mse = sse_frames(pred, ref) / (255.0**2 * pred[0].size)
    psnr = np.array([10.0 * math.log10(DATA_RANGE**2 / max(m, MSE_FLOOR)) for m in mse])
    return {"psnr": np.minimum(psnr, PSNR_CAP_DB), "ssim": ssim_frames(pred, ref), "mse": mse}


def _pixel_update(pred, ref) -> dict[str, np.ndarray]:
    """Per-clip values ``{name: (B,) float64}`` of one clip ``(T, H, W, 3)`` or a batch ``(B, T, H, W, 3)``."""
    pred, ref = _as_clips(pred, "pred"), _as_clips(ref, "ref")
    if pred.shape != ref.shape:
        raise ValueError(f"pred {pred.shape} and ref {ref.shape} must have the same shape")
    per_clip = [frame_metrics(p, r) for p, r in zip(pred, ref)]
    return {name: np.array([clip[name].mean() for clip in per_clip]) for name in NAMES}


def _pixel_compute(sums: dict[str, float], count: int) -> dict[str, float]:
    """Means over clips from per-metric sums and the clip count."""
    if int(count) == 0:
        raise ValueError("no clips were added: PixelMetrics.update(pred, ref) first")
    return {name: float(sums[name]) / int(count) for name in NAMES}


def pixel_metrics(pred, ref) -> dict[str, float]:
    """``{"psnr", "ssim", "mse"}`` of one clip ``(T, H, W, 3)`` uint8 against its reference."""
    if np.ndim(pred) != 4:
        raise ValueError(f"pixel_metrics takes one clip (T, H, W, 3), got shape {tuple(np.shape(pred))}")
    values = _pixel_update(pred, ref)
    return _pixel_compute({name: values[name][0] for name in NAMES}, 1)


class PixelScorer:
    """The evaluator's scorer of the ``pixel`` group (on an accelerator the evaluator calls
    :func:`pixel_metrics_torch` itself, with the frames already on the device)."""

    group = "pixel"
    names = NAMES

    def __init__(self, split=None):
        pass

    @classmethod
    def from_config(cls, split, config) -> PixelScorer:
        return cls(split)

    def status(self) -> str | None:
        return None

    def score(self, clip_id: str, pred: np.ndarray, ref: np.ndarray) -> dict[str, float]:
        return pixel_metrics(pred, ref)


def pixel_metrics_torch(pred, ref, frames_per_chunk: int = 8) -> dict[str, float]:
    """:func:`pixel_metrics` of one clip given as uint8 ``(T, H, W, 3)`` torch tensors on any device.

    The same numbers on an accelerator: integer sums of squared differences (int64), and SSIM as a
    float64 separable ``conv2d`` over the valid region (exactly the pixels the OpenCV path averages).
    """
    import torch
    import torch.nn.functional as F

    if pred.shape != ref.shape or pred.ndim != 4 or pred.dtype != torch.uint8 or ref.dtype != torch.uint8:
        raise ValueError(f"pred {tuple(pred.shape)} {pred.dtype} and ref {tuple(ref.shape)} {ref.dtype} must be "
                         "uint8 (T, H, W, 3) of the same shape")
    if min(pred.shape[1:3]) <= 2 * _SSIM_RADIUS:
        size = tuple(pred.shape[1:3])
        raise ValueError(f"SSIM needs frames larger than {2 * _SSIM_RADIUS} x {2 * _SSIM_RADIUS}, got {size}")
    diff = pred.to(torch.int32) - ref.to(torch.int32)
    sse = (diff * diff).flatten(1).sum(dim=1, dtype=torch.int64).cpu().numpy()
    mse = sse / (255.0**2 * pred[0].numel())
    psnr = np.minimum([10.0 * math.log10(DATA_RANGE**2 / max(m, MSE_FLOOR)) for m in mse], PSNR_CAP_DB)
    k = torch.from_numpy(_SSIM_KERNEL.reshape(-1)).to(pred.device)
    kh, kw = k.reshape(1, 1, -1, 1), k.reshape(1, 1, 1, -1)

    def blur(a):  # (N, 1, H, W) -> (N, 1, H - 10, W - 10), valid region only
        return F.conv2d(F.conv2d(a, kh), kw)

    ssim = []
    for start in range(0, len(pred), frames_per_chunk):
        p, r = pred[start : start + frames_per_chunk], ref[start : start + frames_per_chunk]
        x = p.permute(0, 3, 1, 2).reshape(-1, 1, *p.shape[1:3]).to(torch.float64)
        y = r.permute(0, 3, 1, 2).reshape(-1, 1, *r.shape[1:3]).to(torch.float64)
        ux, uy, uxx, uyy, uxy = (blur(a) for a in (x, y, x * x, y * y, x * y))
        uxuy, sq = ux * uy, ux * ux + uy * uy
        s = ((2 * uxuy + _C1) * (2 * (uxy - uxuy) + _C2)) / ((sq + _C1) * (uxx + uyy - sq + _C2))
        frame = s.reshape(len(p), -1).mean(dim=1)
        identical = (p == r).flatten(1).all(dim=1)
        ssim.append(torch.where(identical, torch.ones_like(frame), frame))
    ssim_mean = float(torch.cat(ssim).mean())
    return {"psnr": float(psnr.mean()), "ssim": ssim_mean, "mse": float(mse.mean())}
