"""Evaluator metrics. :data:`METRICS` (:mod:`h2r_bench.metrics.registry`) declares each one once.

Importing this package loads no model and no torch; the modules do:

* :mod:`h2r_bench.metrics.fvd`: standard FVD (Kinetics-400 I3D from :mod:`h2r_bench.metrics.i3d`)
* :mod:`h2r_bench.metrics.pixel`: PSNR / SSIM / MSE
* :mod:`h2r_bench.metrics.motion`: optical-flow motion fidelity (dynamic degree, motion similarity)
* :mod:`h2r_bench.metrics.trajectory`: gripper-trajectory consistency against recorded robot state
* :mod:`h2r_bench.metrics.embodiment`: CLIP, DreamSim and human components, embodiment score
* :mod:`h2r_bench.metrics.bootstrap`: the seeded 95% intervals reported beside every value
* :mod:`h2r_bench.metrics.metric_classes`: the torchmetrics ``Metric`` forms :class:`FVD` and
  :class:`PixelMetrics`, above the functional modules they import (``from h2r_bench.metrics import FVD``
  loads torchmetrics then, not before)
"""

from h2r_bench.metrics.registry import GROUPS, METRICS, Group, MetricInfo

__all__ = ["FVD", "GROUPS", "METRICS", "Group", "MetricInfo", "PixelMetrics"]


def __getattr__(name: str):
    if name in ("FVD", "PixelMetrics"):  # the torchmetrics classes: imported only by those who ask for them
        from h2r_bench.metrics import metric_classes

        return getattr(metric_classes, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
