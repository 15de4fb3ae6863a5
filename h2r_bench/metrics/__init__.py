"""Evaluator metrics: what each one is, which way is better, and where its code lives.

:data:`METRICS` is the one place the evaluator and the leaderboard read a metric's direction, range
and granularity from. Importing this package loads no model and no torch; the modules do:

* :mod:`h2r_bench.metrics.fvd`: standard FVD (Kinetics-400 I3D from :mod:`h2r_bench.metrics.i3d`)
* :mod:`h2r_bench.metrics.pixel`: PSNR / SSIM / MSE
* :mod:`h2r_bench.metrics.embodiment`: CLIP, DreamSim and human components, embodiment score
* :mod:`h2r_bench.metrics.bootstrap`: the seeded 95% intervals reported beside every value
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class MetricInfo:
    """A metric's identity: name, direction, unit and range, and whether it exists per clip."""

    name: str
    higher_is_better: bool
    unit: str
    lower: float
    upper: float
    per_clip: bool
    description: str

    def to_dict(self) -> dict:
        return {
            "name": self.name,
            "higher_is_better": self.higher_is_better,
            "unit": self.unit,
            "range": [self.lower, None if math.isinf(self.upper) else self.upper],
            "per_clip": self.per_clip,
            "description": self.description,
        }


_ALL = (
    MetricInfo("fvd", False, "", 0.0, math.inf, False,
               "standard FVD, Kinetics-400 I3D logits, N-1 covariance; split-level, depends on clip count"),
    MetricInfo("psnr", True, "dB", 0.0, 100.0, True, "per-frame PSNR on [0, 1], capped at 100 dB, mean over frames"),
    MetricInfo("ssim", True, "", -1.0, 1.0, True, "per-frame 2-D SSIM (Gaussian 11x11, sigma 1.5), mean over frames"),
    MetricInfo("mse", False, "", 0.0, 1.0, True, "per-frame MSE on [0, 1], mean over frames"),
    MetricInfo("clip_similarity", True, "", 0.0, 1.0, True, "(cos + 1) / 2 of CLIP image embeddings, frame-paired"),
    MetricInfo("dreamsim_similarity", True, "", 0.0, 1.0, True, "1 - DreamSim distance, frame-paired"),
    MetricInfo("human_score", True, "", 0.0, 1.0, True, "human embodiment rating from a score file"),
    MetricInfo("embodiment", True, "", 0.0, 100.0, True, "100 x mean of the available embodiment components"),
    MetricInfo("exec_sr", True, "%", 0.0, 100.0, True,
               "automatic, sim-only: 100 if a Panda following the video's estimated gripper trajectory in "
               "H2R-Kitchen-v0 passes the task's success test, else 0 (`h2r-bench execute`)"),
)

METRICS: dict[str, MetricInfo] = {m.name: m for m in _ALL}

__all__ = ["METRICS", "MetricInfo"]
