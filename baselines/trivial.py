"""Trivial floors and the oracle: what any real model must beat, and a check of the metrics."""

from __future__ import annotations

import torch

from h2r_bench.models.base import ModelInput, VideoModel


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
    name = "ground-truth"
    description = "oracle: returns the reference robot video (upper bound; checks the metrics)"
    uses_reference = True

    def generate(self, inputs: ModelInput) -> torch.Tensor:
        return inputs.reference_robot.clone()
