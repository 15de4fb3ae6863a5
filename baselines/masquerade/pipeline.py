"""The Masquerade pipeline: hands -> segment -> inpaint -> retarget -> track -> render + composite.

Each stage is a small module with an embedded CPU default; a stage is swapped by name or by
``module:Class`` (``resolve_stage``), so a heavy model (HaMeR, SAM2, ProPainter) drops in without
touching the rest. ``Pipeline.__call__`` turns one human clip into a robot clip plus its
diagnostics: the failures of every stage, counted per clip (they become ``per_clip.jsonl`` columns
and sums in ``metrics.json``).
"""

from __future__ import annotations

import importlib
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from h2r_bench.baselines.masquerade import hands as hands_mod
from h2r_bench.baselines.masquerade import inpaint as inpaint_mod
from h2r_bench.baselines.masquerade import light as light_mod
from h2r_bench.baselines.masquerade import segment as segment_mod
from h2r_bench.baselines.masquerade.retarget import retarget
from h2r_bench.calibration import Calibration, default_calibration
from h2r_bench.errors import ModelError

BUILTIN_STAGES: dict[str, dict[str, Any]] = {
    "hands": {"mediapipe": hands_mod.MediaPipeHands, "gt": hands_mod.GroundTruthHands},
    "segment": {"keypoints": segment_mod.KeypointSegmenter, "gt": segment_mod.GroundTruthMask},
    "inpaint": {"temporal": inpaint_mod.TemporalInpainter},
    "light": {"default": light_mod.DefaultLight, "hand": light_mod.HandLight},
}


def resolve_stage(kind: str, spec: str) -> Any:
    """A stage object from a built-in name or ``module:Class`` (a class, constructed without arguments); every way a
    ``module:Class`` can fail (import, not a class, its constructor) is one ``ModelError`` line. Only the user's own
    command line names a ``module:Class`` (a run record may not: ``Option.record_choices``)."""
    if spec in BUILTIN_STAGES[kind]:
        return BUILTIN_STAGES[kind][spec]()
    module, sep, attr = spec.partition(":")
    fix = f"give a built-in ({', '.join(BUILTIN_STAGES[kind])}) or module:Class of a class whose instances are called"
    if not sep or not module or not attr:
        raise ModelError(f"masquerade: {kind}={spec!r} is neither a built-in nor module:Class; {fix}")
    try:
        target = getattr(importlib.import_module(module), attr)
    except Exception as err:  # the module's own code ran: any error it raises is the stage's failure to load
        raise ModelError(f"masquerade: cannot load the {kind} stage {spec!r} ({type(err).__name__}: {err}); "
                         f"{fix}") from None
    if not isinstance(target, type):
        raise ModelError(f"masquerade: {kind}={spec!r} names a {type(target).__name__}, not a class; {fix}")
    try:
        stage = target()
    except Exception as err:
        raise ModelError(f"masquerade: the {kind} stage {spec!r} cannot be constructed without arguments "
                         f"({type(err).__name__}: {err}); {fix}") from None
    if not callable(stage):
        raise ModelError(f"masquerade: the {kind} stage {spec!r} makes {type(stage).__name__} objects, which cannot be "
                         f"called; {fix}")
    return stage


@dataclass
class PipelineConfig:
    hands: str = "mediapipe"
    segment: str = "keypoints"
    inpaint: str = "temporal"
    light: str = "default"
    down: float = 1.0  # lean of the gripper's approach toward straight down (retarget)
    smooth: int = 3
    carry: int = 4
    physics: bool = True  # track with the torque controller (else kinematic IK per frame)
    retarget: str = "calibrated"  # the fitted hand -> gripper mapping (calibrate.py), or "rule" (uncalibrated)
    calibration: str | None = None  # a calibration file (default: the shipped calibration.json)
    pedestal: bool | None = None  # draw the sim's pedestal under the arm (default: when the base is known)
    occlude: bool | None = None  # the sim counter hides the arm's base (default: when filmed in the sim world)
    shift_cm: float = 0.0  # probe: every gripper target moved this far along world +y
    never_close: bool = False  # probe: the gripper stays open


@dataclass
class PipelineOutput:
    video: np.ndarray  # (T, H, W, 3) uint8
    diagnostics: dict[str, Any]
    hand_mask: np.ndarray
    robot_mask: np.ndarray
    timings: dict[str, float] = field(default_factory=dict)
    states: dict[str, np.ndarray] = field(default_factory=dict)  # per arm: (T, 8) tracked grip-site position, target quaternion wxyz, opening
    targets: dict[str, Any] = field(default_factory=dict)  # per arm: the retargeted `GripperTargets` the Panda followed


def probe(targets, shift_cm: float, never_close: bool):
    """The probes of the metrics (``shift_cm``, ``never_close``): the same targets with one thing wrong."""
    from dataclasses import replace

    from h2r_bench.baselines.masquerade.retarget import MAX_OPENING

    if shift_cm:
        targets = replace(targets, pos=targets.pos + np.array([0.0, shift_cm / 100.0, 0.0]))
    if never_close:
        targets = replace(targets, opening=np.full_like(targets.opening, MAX_OPENING))
    return targets


class Pipeline:
    """One configured pipeline; ``pipeline(video, calibration, privileged)`` -> :class:`PipelineOutput`."""

    def __init__(self, config: PipelineConfig | None = None):
        self.config = config or PipelineConfig()
        self.hands = resolve_stage("hands", self.config.hands)
        self.segmenter = resolve_stage("segment", self.config.segment)
        self.inpainter = resolve_stage("inpaint", self.config.inpaint)
        self.light = resolve_stage("light", self.config.light)
        if self.config.retarget not in ("calibrated", "rule"):
            raise ModelError(f"masquerade: retarget must be calibrated or rule, got {self.config.retarget!r}")
        self.calibration = None
        if self.config.retarget == "calibrated":
            from h2r_bench.baselines.masquerade.calibrate import load_calibration

            self.calibration = load_calibration(self.config.calibration)

    @staticmethod
    def world():
        from h2r_bench.envs.scene import get_world

        return get_world()

    def __call__(self, video: np.ndarray, calib: Calibration | None = None, privileged: dict | None = None,
                 task: str | None = None) -> PipelineOutput:
        """``task``: the clip's task text (which entry of the calibration applies)."""
        from h2r_bench.baselines.masquerade.composite import render_arms
        from h2r_bench.baselines.masquerade.track import TRACKING_TOLERANCE, track
        from h2r_bench.envs.geometry import quat_from_mat
        from h2r_bench.envs.robot_render import robot_base_at

        video = np.asarray(video)
        num = len(video)
        calib = calib or default_calibration(video.shape[2], video.shape[1])
        timings: dict[str, float] = {}
        clock = time.perf_counter()

        def lap(name: str) -> None:
            nonlocal clock
            now = time.perf_counter()
            timings[name] = now - clock
            clock = now

        tracks = self.hands(video, calib, privileged)
        tracks, extra_hand = hands_mod.for_known_arms(tracks, calib)  # the robots present, when known
        lap("hands")
        hand_mask = self.segmenter(video, tracks, privileged)
        lap("segment")
        erased = self.inpainter(video, hand_mask, still=calib.is_still())
        lap("inpaint")
        task_fit = self.calibration.for_task(task, self.config.hands) if self.calibration else (None, None)
        depth = None
        if self.calibration and self.config.hands in self.calibration.sources and self.config.hands != "gt":
            from h2r_bench.baselines.masquerade.depth import describe, place_hand
            from h2r_bench.envs.scene import COUNTER_TOP

            scale = self.calibration.depth_scale(self.config.hands, calib.is_still())
            surface = COUNTER_TOP if calib.source == "sim recipe" else None  # the sim kitchen's counter, as for occlusion
            cams = calib.poses(num)[:, :3, 3]
            depth = {}
            for side, tr in tracks.items():
                if tr.present.any():
                    tr.kp3d, record = place_hand(tr.kp3d, cams, scale, task_fit[1].depth_prior, surface)
                    depth[side] = describe(record)
        targets = {side: retarget(tr.kp3d, self.config.down, self.config.smooth, self.config.carry, task_fit[1])
                   for side, tr in tracks.items()}
        targets = {s: probe(t, self.config.shift_cm, self.config.never_close) for s, t in targets.items() if t is not None}
        lap("retarget")
        world = self.world()
        lighting = self.light(world, video, calib, privileged, hand_mask)
        light_mod.dress(world, lighting)
        lap("light")
        pedestal = self.config.pedestal if self.config.pedestal is not None else "robot_bases" not in calib.defaults
        arms, runs, states = [], {}, {}
        for side, tgt in targets.items():
            base = calib.robot_base(side)
            with robot_base_at(world, base, pedestal):
                run = track(world, tgt, physics=self.config.physics)
                quats = np.array([quat_from_mat(m) for m in tgt.mat])
            arms.append((base, run))
            runs[side] = run
            states[side] = np.concatenate([run.eef_pos, quats, run.opening[:, None]], axis=1).astype(np.float32)
        lap("track")
        if arms:
            occlude = self.config.occlude if self.config.occlude is not None else calib.source == "sim recipe"
            comp = render_arms(world, arms, calib, erased.frames, pedestal, occlude)
            frames, robot_mask, colliding = comp.frames, comp.robot_mask, comp.arms_colliding
        else:  # no hand in the whole clip: nothing to erase or replace, recorded as such
            frames, robot_mask, colliding = erased.frames, np.zeros(hand_mask.shape, bool), np.zeros(num, bool)
        lap("render")

        seen_any = np.zeros(num, bool)
        for tr in tracks.values():
            seen_any |= tr.present
        diag: dict[str, Any] = {
            "frames": num,
            "arms": len(arms),
            "hands_seen": sorted(targets),
            "frames_without_hand": int((~seen_any).sum()),
            **{f"frames_{side}_hand": int(tr.present.sum()) for side, tr in tracks.items()},
            "frames_handedness_relabelled": int(sum(tr.relabelled for tr in tracks.values())),
            "frames_extra_hand_dropped": extra_hand,
            "frames_carried": int(sum(t.carried.sum() for t in targets.values())),
            "frames_held": int(sum(t.held.sum() for t in targets.values())),
            "frames_out_of_reach": int(sum(r.out_of_reach.sum() for r in runs.values())),
            "frames_tracking_error": int(sum((r.error > TRACKING_TOLERANCE).sum() for r in runs.values())),
            "tracking_error_mean_m": float(np.mean([r.error.mean() for r in runs.values()])) if runs else 0.0,
            "frames_arms_colliding": int(colliding.sum()),
            "inpaint_residue_px": int(erased.residue.sum()),
            "inpaint_masked_px": int(erased.masked.sum()),
            "frames_inpaint_residue": int((erased.residue > 0).sum()),
            "no_hand_in_clip": not arms,
            "calibration_defaults": list(calib.defaults),
            "retarget": self.config.retarget + (f" ({task_fit[0]})" if task_fit[0] else ""),
            "hand_depth": "; ".join(f"{side}: {text}" for side, text in depth.items()) if depth is not None
            else "as estimated (ground-truth hands or no calibration)",
            "lighting": lighting,
        }
        return PipelineOutput(frames, diag, hand_mask, robot_mask, timings, states, targets)
