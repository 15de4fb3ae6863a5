"""PSNR, SSIM and MSE between a generated clip and its reference, per frame, then per clip, then per split.

* Frames are compared on [0, 1] (``uint8 / 255`` in float64) with ``data_range=1.0`` given explicitly,
  through torchmetrics' functional API.
* **SSIM** is 2-D, frame by frame (never a 3-D volume), with torchmetrics' default window (Gaussian
  11 x 11, sigma 1.5, K1 0.01, K2 0.03), averaged over the three RGB channels and over the pixels
  whose window lies inside the frame (a 5-pixel border is left out, as in Wang et al. 2004 and
  scikit-image): torchmetrics' own mean also takes in that border, computed on reflect-padded frames,
  which moves SSIM by up to ~6e-3 on structured frames. scikit-image's ``structural_similarity(ref,
  pred, channel_axis=-1, data_range=1.0, gaussian_weights=True, sigma=1.5,
  use_sample_covariance=False)`` computes the same value. SSIM runs in float32 (float64 grouped
  convolutions are ~25x slower on CPU); it agrees with scikit-image's float64 to ~2e-5, and a frame
  identical to its reference scores exactly 1 (the definition; float32 round-off would miss it).
* **PSNR** of identical frames is infinite; it is capped at :data:`PSNR_CAP_DB` = 100 dB, which is the
  same as flooring each frame's MSE at ``1e-10``: ``psnr = 10 log10(1 / max(mse, 1e-10))``. So no
  value is ever ``inf`` and a ground-truth prediction scores exactly 100.
* A clip's value is the mean over its frames; a split's is the mean over its clips (the PSNR of a
  clip is the mean of its capped frame PSNRs, not the PSNR of its mean MSE).

:func:`pixel_metrics` (one clip) and :class:`PixelMetrics` (a torchmetrics ``Metric`` whose state is
sums and a clip count, ``dist_reduce_fx="sum"``) share :func:`_pixel_update` / :func:`_pixel_compute`.
"""

from __future__ import annotations

import numpy as np
import torch
from torchmetrics import Metric
from torchmetrics.functional import mean_squared_error
from torchmetrics.functional.image import peak_signal_noise_ratio, structural_similarity_index_measure

PSNR_CAP_DB = 100.0
MSE_FLOOR = 10.0 ** (-PSNR_CAP_DB / 10.0)  # 1e-10: the per-frame MSE at which PSNR reaches the cap
DATA_RANGE = 1.0
NAMES = ("psnr", "ssim", "mse")
_FRAMES_PER_CHUNK = 8  # bounds SSIM's working memory (~100 MB at 416 x 224)
_SSIM_SIGMA = 1.5
_SSIM_BORDER = int(3.5 * _SSIM_SIGMA + 0.5)  # half the Gaussian window torchmetrics builds (11 x 11)


def _as_clips(x: torch.Tensor | np.ndarray, name: str) -> torch.Tensor:
    tensor = torch.from_numpy(np.ascontiguousarray(x)) if isinstance(x, np.ndarray) else x
    if not isinstance(tensor, torch.Tensor):
        raise TypeError(f"{name} must be a torch.Tensor or numpy array, got {type(x).__name__}")
    if tensor.ndim == 4:
        tensor = tensor[None]
    if tensor.ndim != 5 or tensor.shape[-1] != 3 or tensor.dtype != torch.uint8:
        got = f"{tuple(tensor.shape)} {tensor.dtype}"
        raise ValueError(f"{name} must be uint8 (T, H, W, 3) or (B, T, H, W, 3), got {got}")
    return tensor


def frame_metrics(pred: torch.Tensor, ref: torch.Tensor) -> dict[str, torch.Tensor]:
    """Per-frame ``psnr`` (capped), ``ssim``, ``mse`` (each ``(T,)`` float64) of one clip ``(T, H, W, 3)`` uint8."""
    psnr, ssim, mse = [], [], []
    for start in range(0, pred.shape[0], _FRAMES_PER_CHUNK):
        p = pred[start : start + _FRAMES_PER_CHUNK].permute(0, 3, 1, 2).to(torch.float64).contiguous() / 255.0
        r = ref[start : start + _FRAMES_PER_CHUNK].permute(0, 3, 1, 2).to(torch.float64).contiguous() / 255.0
        mse.append(torch.stack([mean_squared_error(p[i], r[i]) for i in range(len(p))]))
        frame_psnr = peak_signal_noise_ratio(p, r, data_range=DATA_RANGE, reduction="none", dim=(1, 2, 3))
        psnr.append(torch.clamp(frame_psnr, max=PSNR_CAP_DB))
        ssim.append(_ssim_frames(p.to(torch.float32), r.to(torch.float32)).to(torch.float64))
    return {"psnr": torch.cat(psnr), "ssim": torch.cat(ssim), "mse": torch.cat(mse)}


def _ssim_frames(pred: torch.Tensor, ref: torch.Tensor) -> torch.Tensor:
    """Per-frame SSIM ``(N,)`` of ``(N, 3, H, W)`` frames on [0, 1], over the window-valid pixels."""
    b = _SSIM_BORDER
    if min(pred.shape[-2:]) <= 2 * b:
        raise ValueError(f"SSIM needs frames larger than {2 * b} x {2 * b}, got {tuple(pred.shape[-2:])}")
    _, full = structural_similarity_index_measure(
        pred, ref, gaussian_kernel=True, sigma=_SSIM_SIGMA, data_range=DATA_RANGE, reduction="none",
        return_full_image=True,
    )
    ssim = full[..., b:-b, b:-b].mean(dim=(1, 2, 3))
    # SSIM(x, x) = 1 by definition; float32 cancellation in flat regions would give 1 - O(1e-5).
    identical = (pred == ref).flatten(1).all(dim=1)
    return torch.where(identical, torch.ones_like(ssim), ssim)


def _pixel_update(pred: torch.Tensor | np.ndarray, ref: torch.Tensor | np.ndarray) -> dict[str, torch.Tensor]:
    """Per-clip values ``{name: (B,) float64}`` of one clip ``(T, H, W, 3)`` or a batch ``(B, T, H, W, 3)``."""
    pred, ref = _as_clips(pred, "pred"), _as_clips(ref, "ref")
    if pred.shape != ref.shape:
        raise ValueError(f"pred {tuple(pred.shape)} and ref {tuple(ref.shape)} must have the same shape")
    per_clip = [frame_metrics(p, r) for p, r in zip(pred, ref)]
    return {name: torch.stack([clip[name].mean() for clip in per_clip]) for name in NAMES}


def _pixel_compute(sums: dict[str, torch.Tensor], count: torch.Tensor | int) -> dict[str, torch.Tensor]:
    """Means over clips from per-metric sums and the clip count."""
    count = torch.as_tensor(count)
    if int(count) == 0:
        raise ValueError("no clips were added: PixelMetrics.update(pred, ref) first")
    return {name: sums[name].to(torch.float64) / count.to(torch.float64) for name in NAMES}


def pixel_metrics(pred: torch.Tensor | np.ndarray, ref: torch.Tensor | np.ndarray) -> dict[str, float]:
    """``{"psnr", "ssim", "mse"}`` of one clip ``(T, H, W, 3)`` uint8 against its reference."""
    if np.ndim(pred) != 4:
        raise ValueError(f"pixel_metrics takes one clip (T, H, W, 3), got shape {tuple(np.shape(pred))}")
    values = _pixel_compute(_pixel_update(pred, ref), 1)
    return {name: float(value) for name, value in values.items()}


class PixelMetrics(Metric):
    """Split-level PSNR / SSIM / MSE: the mean over clips, from distributed-safe sums and a clip count."""

    is_differentiable = False
    higher_is_better = None  # mixed: PSNR and SSIM higher, MSE lower (see h2r_bench.metrics.METRICS)
    full_state_update = False

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        for name in NAMES:
            self.add_state(f"{name}_sum", default=torch.tensor(0.0, dtype=torch.float64), dist_reduce_fx="sum")
        self.add_state("num_clips", default=torch.tensor(0, dtype=torch.long), dist_reduce_fx="sum")

    def update(self, pred: torch.Tensor | np.ndarray, ref: torch.Tensor | np.ndarray) -> None:
        values = _pixel_update(pred, ref)
        for name in NAMES:
            total = getattr(self, f"{name}_sum")
            setattr(self, f"{name}_sum", total + values[name].sum().to(total.device))
        self.num_clips += len(values["psnr"])

    def compute(self) -> dict[str, torch.Tensor]:
        return _pixel_compute({name: getattr(self, f"{name}_sum") for name in NAMES}, self.num_clips)
