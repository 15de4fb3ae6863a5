"""Evaluator metrics. :data:`METRICS` (:mod:`h2r_bench.metrics.registry`) declares each one once.

Importing this package loads no model and no torch; the modules do:

* :mod:`h2r_bench.metrics.fvd`: standard FVD (Kinetics-400 I3D from :mod:`h2r_bench.metrics.i3d`)
* :mod:`h2r_bench.metrics.pixel`: PSNR / SSIM / MSE
* :mod:`h2r_bench.metrics.motion`: optical-flow motion fidelity (dynamic degree, motion similarity)
* :mod:`h2r_bench.metrics.trajectory`: gripper-trajectory consistency against recorded robot state
* :mod:`h2r_bench.metrics.embodiment`: CLIP, DreamSim and human components, embodiment score
* :mod:`h2r_bench.metrics.bootstrap`: the seeded 95% intervals reported beside every value
"""

from h2r_bench.metrics.registry import GROUPS, METRICS, Group, MetricInfo

__all__ = ["GROUPS", "METRICS", "Group", "MetricInfo"]
