"""The model adapter contract: what a model is given, what it must return.

A model turns a batch of human clips into robot videos of the protocol's shape. In ``h2r`` mode it
sees the human video and the task text; in ``hi2r`` mode also the first robot frame. It never sees
the reference robot video, except an *oracle* (``uses_reference = True``), which exists to check
the metrics and is marked as such in every result.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, ClassVar, Literal

import torch

from h2r_bench.dataset.loader import ClipBatch
from h2r_bench.errors import ModelError
from h2r_bench.models.options import Option, check_options, output_tag, parse_model_args  # noqa: F401 (re-exported)
from h2r_bench.protocol import PROTOCOL, ClipSpec

Mode = Literal["h2r", "hi2r"]
MODES: tuple[Mode, ...] = ("h2r", "hi2r")


@dataclass
class ModelInput:
    """What a model is allowed to see for one batch. Videos are (B, T, H, W, 3) uint8."""

    human: torch.Tensor
    task: list[str]
    clip_ids: list[str]
    mode: Mode
    seeds: list[int]
    first_robot_frame: torch.Tensor | None = None  # (B, H, W, 3); hi2r only
    reference_robot: torch.Tensor | None = None  # oracles only
    # Per clip, the split's labels (masks, 3-D keypoints, poses: the sidecar extras plus state/action);
    # only for models that declare ``uses_privileged`` and are marked privileged in every result.
    privileged: list[dict[str, Any]] | None = None
    # Per clip, how the scene was filmed (`h2r_bench.calibration.Calibration`: intrinsics, per-frame
    # camera poses and robot base poses where known) or None; every model may use it.
    calibration: list[Any] | None = None

    @classmethod
    def from_batch(cls, batch: ClipBatch, mode: Mode, seeds: list[int], with_reference: bool = False,
                   with_privileged: bool = False) -> ModelInput:
        return cls(
            human=batch.human,
            task=batch.task,
            clip_ids=batch.clip_ids,
            mode=mode,
            seeds=seeds,
            first_robot_frame=batch.first_robot_frame if mode == "hi2r" else None,
            reference_robot=batch.robot if with_reference else None,
            privileged=batch.labels if with_privileged else None,
            calibration=batch.calibration,
        )


class VideoModel(ABC):
    """Base class of every model adapter (trivial floors, Masquerade, Mitty, API adapters, third parties)."""

    name: ClassVar[str]
    description: ClassVar[str]
    modes: ClassVar[frozenset[str]] = frozenset(MODES)
    uses_reference: ClassVar[bool] = False  # an oracle: sees the reference robot video
    uses_privileged: ClassVar[bool] = False  # sees the split's labels (masks, keypoints, poses)
    # Options a user may set (``run --model-arg key=value``): name -> `Option` (type, range, help line).
    options: ClassVar[dict[str, Option]] = {}

    def __init__(self, device: str = "cpu", **config: Any):
        self.device = device
        self.config = self.check_options(config)

    @classmethod
    def check_options(cls, config: dict[str, Any]) -> dict[str, Any]:
        """``config`` parsed and checked against :attr:`options` (``ModelError``, one line); loads nothing."""
        return check_options(cls.name, cls.options, config)

    @classmethod
    def output_tag(cls, config: dict[str, Any]) -> str:
        """A short hash of the options in ``config`` that change what the model makes ("" if none): run's --out."""
        return output_tag(cls.options, cls.check_options(config))

    @abstractmethod
    def generate(self, inputs: ModelInput) -> torch.Tensor:
        """Robot videos (B, T, H, W, 3) uint8 for the batch, one per clip id, in order."""

    def diagnostics(self, clip_id: str) -> dict[str, Any]:
        """Per-clip facts about how the clip was made (latency, cost, failure counts: JSON scalars or short
        lists), read by the runner once after the clip's video is returned; they land in the clip's
        ``per_clip`` row under ``diagnostics`` and numeric ones are summed in metrics.json's ``diagnostics``.
        Default: what ``generate`` left in ``self.clip_diagnostics[clip_id]``, else none."""
        return getattr(self, "clip_diagnostics", {}).pop(clip_id, {})

    def check_diagnostics(self, diagnostics: dict[str, Any], meta: dict[str, Any]) -> dict[str, Any]:
        """Compare a clip's diagnostics with the split's metadata of that clip (e.g. which hands it shows).

        Called after every video is written, so the metadata cannot reach the output.
        """
        return diagnostics

    def info(self) -> dict[str, Any]:
        """Recorded in metrics.json: which model, configured how, with which weights."""
        from h2r_bench.text import redact_values  # an endpoint's user:token@ or ?token= never reaches a file

        return {"name": self.name, "description": self.description, "weights": None, "config": redact_values(self.config),
                "oracle": self.uses_reference, "privileged": self.uses_privileged}

    def check_output(self, videos: torch.Tensor, inputs: ModelInput, spec: ClipSpec = PROTOCOL) -> torch.Tensor:
        expected = (len(inputs.clip_ids), *spec.clip_shape)
        if tuple(videos.shape) != expected or videos.dtype != torch.uint8:
            raise ModelError(f"model {self.name} returned {tuple(videos.shape)} {videos.dtype}, expected {expected} torch.uint8")
        return videos
