"""``masquerade`` and ``masquerade-gt-pose``: the pipeline as a model adapter.

``masquerade`` estimates everything from the human video (MediaPipe keypoints, keypoint masks) and
uses only the clip's camera calibration. ``masquerade-gt-pose`` reads the sim split's ground-truth
3-D hand keypoints and hand masks (privileged labels): the pipeline's ceiling, marked privileged in
every result. Both report per-clip failure counts through ``clip_diagnostics``.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
import torch

from h2r_bench.models.base import ModelInput, VideoModel
from h2r_bench.models.options import Option

OPTIONS = {
    "hands": Option("hand keypoint stage: mediapipe (default for masquerade), gt, or module:Class (HaMeR, WiLoR hooks)",
                    from_record=True, record_choices=("mediapipe", "gt")),
    "segment": Option("hand mask stage: keypoints (default), gt, or module:Class (SAM2 hook)", from_record=True,
                      record_choices=("keypoints", "gt")),
    "light": Option("lighting of the pasted arm: default (the sim's neutral light), hand (fit to the hand; needs its "
                    "pose) or module:Class", from_record=True, record_choices=("default", "hand")),
    "inpaint": Option("inpainting stage: temporal (default) or module:Class (E2FGVI / ProPainter hook)", from_record=True,
                      record_choices=("temporal",)),
    "down": Option("lean of the gripper's approach toward straight down (default 1: top-down, as the sim robot grasps)",
                   float, minimum=0, maximum=1, from_record=True),
    "smooth": Option("moving-average window of the gripper targets, frames (default 3)", int, minimum=1, from_record=True),
    "carry": Option("frames a lost hand's last target is carried forward before it counts as held (default 4)", int,
                    minimum=0, from_record=True),
    "physics": Option("track with the torque controller (true, default) or kinematic IK per frame (false)", bool,
                      from_record=True),
    "retarget": Option("hand -> gripper mapping: calibrated (default: fitted on sim train splits, calibration.json) or "
                       "rule", choices=("calibrated", "rule"), from_record=True),
    "calibration": Option("a calibration file for retarget=calibrated (default: the shipped one)"),
    "pedestal": Option("draw the sim's pedestal under the arm (default: when the split gives the robot base)", bool,
                       from_record=True),
    "occlude": Option("let the sim kitchen's counter hide the arm's base (default: when the clip is filmed in the sim "
                      "world)", bool, from_record=True),
    # probes of the metrics (docs/metrics.md): the same video with one thing wrong, by a known amount
    "shift_cm": Option("probe: move every gripper target this far along world +y (sideways), cm (default 0)", float,
                       minimum=0, maximum=50, from_record=True),
    "never_close": Option("probe: the gripper never closes (default false)", bool, from_record=True),
}


class Masquerade(VideoModel):
    name = "masquerade"
    description = ("rendering pipeline: MediaPipe hands, keypoint mask, temporal inpainting, retargeted Panda "
                   "rendered in the sim world and composited (estimates everything from the video)")
    options: ClassVar[dict[str, Option]] = OPTIONS
    defaults: ClassVar[dict[str, Any]] = {"hands": "mediapipe", "segment": "keypoints"}

    def __init__(self, device: str = "cpu", **config: Any):
        super().__init__(device=device, **config)
        from h2r_bench.baselines.masquerade.pipeline import Pipeline, PipelineConfig

        settings = {**self.defaults, **self.config}
        self.pipeline = Pipeline(PipelineConfig(**settings))
        self.clip_diagnostics: dict[str, dict[str, Any]] = {}

    def generate(self, inputs: ModelInput) -> torch.Tensor:
        videos = []
        for i, clip_id in enumerate(inputs.clip_ids):
            calib = inputs.calibration[i] if inputs.calibration else None
            privileged = inputs.privileged[i] if inputs.privileged else None
            out = self.pipeline(inputs.human[i].numpy(), calib, privileged, inputs.task[i])
            self.clip_diagnostics[clip_id] = out.diagnostics
            videos.append(out.video)
        return torch.from_numpy(np.stack(videos))

    def check_diagnostics(self, diagnostics: dict[str, Any], meta: dict[str, Any]) -> dict[str, Any]:
        """Left/right swap where the split says which hands a clip shows: frames of a hand it does not show."""
        truth = meta.get("hands")
        if truth:
            diagnostics = {**diagnostics, "frames_wrong_hand": int(sum(
                diagnostics.get(f"frames_{side}_hand", 0) for side in ("right", "left") if side not in truth))}
        return diagnostics

    def info(self) -> dict[str, Any]:
        info = super().info()
        info["config"] = {**self.defaults, **self.config}
        info["weights"] = "mediapipe 0.10.14 bundled hand models" if info["config"]["hands"] == "mediapipe" else None
        cal = self.pipeline.calibration
        info["retarget"] = cal.provenance() if cal else {"rule": "uncalibrated (thumb-index midpoint)"}
        probe = [f"grip targets moved {self.config['shift_cm']:g} cm sideways"] if self.config.get("shift_cm") else []
        probe += ["gripper never closes"] if self.config.get("never_close") else []
        if probe:
            info["probe"] = "; ".join(probe)
            info["description"] = f"{self.description} -- {info['probe']} (a probe of the metrics, not a method)"
        return info


class MasqueradeGTPose(Masquerade):
    name = "masquerade-gt-pose"
    description = ("Masquerade with the sim split's ground-truth 3-D hand keypoints and hand masks "
                   "and the light measured on the ground-truth hand (privileged: the pipeline's ceiling)")
    uses_privileged = True
    defaults: ClassVar[dict[str, Any]] = {"hands": "gt", "segment": "gt", "light": "hand"}
