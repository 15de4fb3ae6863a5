"""Trivial floors and the oracle: what any real model must beat, and a check of the metrics."""

from __future__ import annotations

import torch

from h2r_bench.models.base import ModelInput, VideoModel
from h2r_bench.models.options import Option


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

    ``alter=reversed`` plays it backwards, ``shuffled`` in a random order of frames (seeded per clip), ``still``
    repeats its frame 0. A metric that scores one of these above a real method is broken (docs/metrics.md).
    """

    name = "ground-truth"
    description = "oracle: returns the reference robot video (upper bound; checks the metrics)"
    uses_reference = True
    ALTERATIONS = ("none", "reversed", "shuffled", "still")
    options = {"alter": Option("break the reference on purpose to probe the metrics (default none)", str,
                               choices=ALTERATIONS)}

    def __init__(self, device: str = "cpu", **config):
        super().__init__(device=device, **config)
        self.alter = self.config.get("alter", "none")

    def generate(self, inputs: ModelInput) -> torch.Tensor:
        video = inputs.reference_robot.clone()
        if self.alter == "reversed":
            return video.flip(1)
        if self.alter == "still":
            return video[:, :1].expand_as(video).contiguous()
        if self.alter == "shuffled":
            orders = [torch.randperm(video.shape[1], generator=torch.Generator().manual_seed(int(s))) for s in inputs.seeds]
            return torch.stack([v[order] for v, order in zip(video, orders)])
        return video

    def info(self):
        info = super().info()
        if self.alter != "none":
            info["description"] = f"the reference robot video, {self.alter} (a probe of the metrics, not a method)"
        return info
