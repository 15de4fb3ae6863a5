"""The torchmetrics ``Metric`` forms of the evaluator's metrics, for users who put them in a training loop.

:class:`PixelMetrics` (PSNR / SSIM / MSE, state = sums and a clip count, ``dist_reduce_fx="sum"``)
and :class:`FVD` (state = the concatenated features of both sets, ``dist_reduce_fx="cat"``) sync across
processes like any torchmetrics metric. They share their maths with the functional forms in
:mod:`h2r_bench.metrics.pixel` and :mod:`h2r_bench.metrics.fvd`. The evaluator itself does not use
them (it gathers through ``torch.distributed`` directly), so ``h2r-bench eval`` never imports
torchmetrics, which pulls in torchvision, ``torch._dynamo``, transformers and matplotlib (~1 GB, ~5 s).
This module sits above the functional ones (torchmetrics' seam): it imports them, they never import it.
``from h2r_bench.metrics import FVD, PixelMetrics`` resolves to these classes.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import torch
from torchmetrics import Metric
from torchmetrics.utilities import dim_zero_cat

from h2r_bench.metrics.fvd import DEFAULT_FVD_BOOTSTRAP, FVDReport, I3DFeatureExtractor, Videos, fvd_report
from h2r_bench.metrics.pixel import NAMES, _pixel_compute, _pixel_update

__all__ = ["FVD", "PixelMetrics"]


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
            added = torch.tensor(values[name].sum(), dtype=torch.float64, device=total.device)
            setattr(self, f"{name}_sum", total + added)
        self.num_clips += len(values["psnr"])

    def compute(self) -> dict[str, torch.Tensor]:
        sums = {name: float(getattr(self, f"{name}_sum")) for name in NAMES}
        means = _pixel_compute(sums, int(self.num_clips))
        return {name: torch.tensor(value, dtype=torch.float64) for name, value in means.items()}


class FVD(Metric):
    """Standard FVD as a torchmetrics ``Metric``; the state is the concatenated features of both sets.

    ``update(videos, real=True)`` / ``update(videos, real=False)``, or ``update(real=..., fake=...)``.
    A 5-D uint8 input ``(B, T, H, W, 3)`` is a batch of videos; a 2-D input ``(B, D)`` is features
    already extracted (e.g. from a :class:`FeatureCache`). For a paired bootstrap, add real and fake
    clips in the same order (across processes too: ``cat`` keeps rank order).
    """

    is_differentiable = False
    higher_is_better = False
    full_state_update = False
    plot_lower_bound = 0.0

    def __init__(self, extractor: Callable[[Videos], np.ndarray] | None = None, **kwargs):
        super().__init__(**kwargs)
        self._extractor = extractor
        self.add_state("real_features", default=[], dist_reduce_fx="cat")
        self.add_state("fake_features", default=[], dist_reduce_fx="cat")

    @property
    def extractor(self) -> Callable[[Videos], np.ndarray]:
        if self._extractor is None:
            self._extractor = I3DFeatureExtractor(device=self.device)
        return self._extractor

    def update(self, videos: Videos | None = None, real: bool | Videos | None = None, fake: Videos | None = None):
        if videos is not None:
            if not isinstance(real, bool) or fake is not None:
                raise ValueError("FVD.update(videos, real=...) needs real=True or real=False (and no fake=)")
            self._add(videos, real)
            return
        if real is None and fake is None:
            raise ValueError("FVD.update() needs videos with real=True/False, or real= and/or fake= batches")
        if real is not None:
            self._add(real, True)
        if fake is not None:
            self._add(fake, False)

    def _add(self, batch: Videos | bool, is_real: bool) -> None:
        if isinstance(batch, bool):
            raise TypeError("FVD.update(real=...) with no videos: pass update(videos, real=True)")
        ndim = batch.ndim
        if ndim == 2:
            feats = torch.as_tensor(np.asarray(batch, dtype=np.float64) if isinstance(batch, np.ndarray) else batch)
        elif ndim == 5:
            feats = torch.from_numpy(self.extractor(batch))
        else:
            shape = tuple(batch.shape)
            raise ValueError(f"FVD.update: expected videos (B, T, H, W, 3) or features (B, D), got {shape}")
        (self.real_features if is_real else self.fake_features).append(feats.to(self.device, torch.float64))

    def _features(self) -> tuple[np.ndarray, np.ndarray]:
        for name, state in (("real", self.real_features), ("fake", self.fake_features)):
            if isinstance(state, list) and not state:
                raise ValueError(f"FVD: no {name} clips were added; call update(videos, real={name == 'real'}) first")
        real, fake = dim_zero_cat(self.real_features), dim_zero_cat(self.fake_features)
        return real.cpu().numpy(), fake.cpu().numpy()

    def compute(self) -> torch.Tensor:
        real, fake = self._features()
        return torch.tensor(fvd_report(real, fake, num_bootstrap=0).value, dtype=torch.float64)

    def report(self, *, num_bootstrap: int = DEFAULT_FVD_BOOTSTRAP, seed: int = 0, level: float = 0.95) -> FVDReport:
        """FVD with clip counts and bootstrap interval, over the states synced across processes."""
        with self.sync_context():
            real, fake = self._features()
        return fvd_report(real, fake, num_bootstrap=num_bootstrap, seed=seed, level=level)


