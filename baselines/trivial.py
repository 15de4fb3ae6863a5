"""Trivial floors and the oracle: what any real model must beat, and a check of the metrics."""

from __future__ import annotations

import numpy as np
import torch

from h2r_bench.models.base import ModelInput, VideoModel
from h2r_bench.models.options import Option
from h2r_bench.probes import PROBES, alter


class CopyHuman(VideoModel):
    name = "copy-human"
    description = "returns the human video unchanged (floor: right scene and motion, wrong embodiment)"

    def generate(self, inputs: ModelInput) -> torch.Tensor:
        return inputs.human.clone()


class FirstFrame(VideoModel):
    name = "first-frame"
    description = "repeats the first robot frame for every frame (floor: right embodiment, no motion)"
    modes = frozenset({"hi2r"})

    def generate(self, inputs: ModelInput) -> torch.Tensor:
        frames = inputs.first_robot_frame
        return frames[:, None].expand(-1, inputs.human.shape[1], -1, -1, -1).contiguous()


class GroundTruth(VideoModel):
    """The reference robot video: the ceiling of every metric; ``alter`` breaks it on purpose, to test the metrics.

    ``alter`` takes a probe of :mod:`h2r_bench.probes` (``reversed``, ``shuffled``, ``still``, ``frozen``, ``blur``,
    ``noise``, ``black``, ``grey``, ``flashing``), seeded per clip. A metric that scores one of these above a real
    method is broken (docs/metrics.md).
    """

    name = "ground-truth"
    description = "oracle: returns the reference robot video (upper bound; checks the metrics)"
    uses_reference = True
    ALTERATIONS = ("none", *PROBES)
    options = {"alter": Option("break the reference on purpose to probe the metrics (default none)", str,
                               choices=ALTERATIONS, from_record=True)}

    def __init__(self, device: str = "cpu", **config):
        super().__init__(device=device, **config)
        self.alter = self.config.get("alter", "none")

    def generate(self, inputs: ModelInput) -> torch.Tensor:
        video = inputs.reference_robot.clone()
        if self.alter == "none":
            return video
        return torch.from_numpy(np.stack([alter(v.numpy(), self.alter, int(s)) for v, s in zip(video, inputs.seeds)]))

    def info(self):
        info = super().info()
        if self.alter != "none":
            info["description"] = f"the reference robot video, {PROBES[self.alter]} (a probe of the metrics, not a method)"
            info["probe"] = self.alter
        return info
