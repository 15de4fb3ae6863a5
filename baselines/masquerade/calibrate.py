"""Calibrated retargeting: how a Panda holds what a human hand holds, fitted on sim train splits.

The rule of :mod:`~h2r_bench.baselines.masquerade.retarget` (grip site at the thumb-index midpoint, opening = the
thumb-index distance) puts the gripper 9-16 cm from where the sim's robot holds the object, 45 degrees off in yaw,
and closes it at the wrong frames (``benchmarks/masquerade_stages.py``): a human hand grasps a cube from the side,
pushes a box with the palm, while the Panda grasps top-down and pushes with closed fingers. A human video shows
the hand; what the robot must do with the object is the same. So, per task (the task text names it; unknown texts
use the entry fitted on every task together), in the spirit of Phantom's hand-to-gripper mapping:

* **grip site** = thumb-index midpoint + ``H_t @ offset``, ``H_t`` the hand's own frame (closing axis thumb ->
  index, approach from the knuckles to the fingertips, no lean): ``offset`` = the mean of ``H_t^T (q_t - p_t)``
  (recorded grip site ``q``, midpoint ``p``) over the frames where the hand holds the object (the clip's
  recorded ``contact`` .. ``release`` phases), so the gripper is where the robot's was when it mattered;
* **orientation**: top-down (as the sim's robot grasps); its yaw either the hand's closing-axis yaw + ``yaw_offset``
  (``yaw_mode: hand``) or a fixed world yaw (``world``), whichever fits the recorded yaw better over the same frames
  (circular means, period pi: a parallel gripper);
* **closing**: closed where the thumb-index aperture, ``shift`` frames earlier, is below ``close_below``; both
  chosen, where most of the task's clips have the robot close during the clip (a grasp), to close within
  ``CLOSE_TOLERANCE`` frames of the recorded close in the most clips (frame agreement breaking ties), elsewhere
  (closed throughout: push, pull) to agree best with the recorded open/closed state over all frames;
* **approach and retreat**: where the robot closes on the object after reaching it (pick, grab), the hand slides
  into its grasp from the side while the robot comes down from above, so around the closing frame ``c`` the
  offset is a function of the frame: ``close_offsets_m[k]`` for ``t = c + k`` (k from ``-CLOSE_BEFORE`` to
  ``CLOSE_AFTER``), the mean over clips of ``H^T (q - p)`` at the same distance from the recorded close, and
  ``reopen_offsets_m[k]`` likewise after the gripper opens again (the robot lifts away, the hand withdraws
  sideways); elsewhere the steady ``offset``. In the sim's scripted grasps these are nearly constant across
  clips (standard deviation under 1.2 cm from 7 frames before the close on).

One fit per hand source, as the pipeline's hand stage sees hands: ``gt`` (the split's ground-truth 3-D keypoints,
``masquerade-gt-pose``) and ``mediapipe`` (MediaPipe Hands lifted to 3-D by PnP, the default ``masquerade``). PnP of
MediaPipe's metric landmarks puts the sim hand too near the camera, so the ``mediapipe`` source first fits a
**depth scale** per camera kind (still or moving): the median ratio of the true to the estimated distance from
the camera, applied about the camera centre (the projection is unchanged); its offsets are then fitted on the
rescaled estimates, so they absorb what bias is left. An estimated hand is also placed by the depth stage
(:mod:`~h2r_bench.baselines.masquerade.depth`: smoothing, and on the sim counter an anchor and a floor, whose
per-task priors, ``depth_prior``, come from the ground-truth hands of the same clips), and its offset may be held
in the world frame instead of the hand's (``offset_mode``, whichever leaves the smaller residual: an estimated
hand's orientation is noisy); the ``gt`` source keeps the hand's frame. Fitted on the train splits only (never a
test split) by::

    python -m h2r_bench.baselines.masquerade.calibrate --split sim-h2r/train --split sim-epic/train \\
        --mediapipe-clips 48 --out baselines/masquerade/calibration.json

The file (``h2r-bench.masquerade-calibration/1``) records the robot, the hand keypoint convention, the splits and
manifests it was fitted on, the command and each task's fit quality. ``retarget=rule`` keeps the uncalibrated
mapping for comparison.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from h2r_bench.baselines.masquerade.depth import SMOOTH_FRAMES, DepthPrior, place_hand
from h2r_bench.baselines.masquerade.retarget import (  # noqa: F401  (shared with the retargeting; also this module's API)
    closed_from_aperture,
    hand_frames,
    hand_yaw,
    midpoints_and_apertures,
    transitions,
)
from h2r_bench.errors import ModelError

FORMAT = "h2r-bench.masquerade-calibration/1"
ROBOT = "panda"  # the robot (and gripper) the offsets are for
HAND = "mediapipe-21"  # the hand keypoint convention (21 MediaPipe-ordered points, metres, world frame)
SHIPPED = Path(__file__).parent / "calibration.json"
ALL_TASKS = "*"  # the entry fitted on every task together, for task texts the file does not know
SHIFTS = range(-6, 7)
THRESHOLDS = np.round(np.arange(0.030, 0.301, 0.0025), 4)  # up to "always closed" for an estimated hand (its aperture runs large)


@dataclass(frozen=True)
class TaskCalibration:
    offset: np.ndarray  # (3,) m, in the hand's frame (or the world's: ``offset_mode``)
    yaw_offset: float  # rad: added to the hand's yaw (yaw_mode "hand"), or the world yaw itself ("world")
    close_below: float  # m of thumb-index aperture
    shift: int  # frames: the aperture `shift` frames earlier decides (positive: the gripper closes later)
    yaw_mode: str = "hand"
    offset_mode: str = "hand"  # the offset (and its profiles) in the hand's frame, or the world's
    close_offsets: dict[int, np.ndarray] | None = None  # frame relative to the close -> (3,) m in the hand's frame
    reopen_offsets: dict[int, np.ndarray] | None = None  # frame relative to the re-open -> (3,) m
    depth_prior: DepthPrior | None = None  # estimated hands only: where along the line of sight (``depth``)


def _task(e: dict) -> TaskCalibration:
    return TaskCalibration(np.asarray(e["offset_m"], float), float(e["yaw_offset_rad"]), float(e["close_below_m"]),
                           int(e["shift_frames"]), str(e["yaw_mode"]), str(e.get("offset_mode", "hand")),
                           _profile(e.get("close_offsets_m")),
                           _profile(e.get("reopen_offsets_m")),
                           DepthPrior.from_json(e["depth_prior"]) if e.get("depth_prior") else None)


class Calibration:
    """A loaded calibration file: ``for_task(text, source)`` -> :class:`TaskCalibration`; ``depth_scale(source, still)``."""

    def __init__(self, data: dict, path: Path | str = "<calibration>", sha256: str | None = None):
        self.data, self.path, self.sha256 = data, str(path), sha256
        self.sources = {src: {name: _task(e) for name, e in entry["tasks"].items()} for src, entry in data["sources"].items()}
        self.texts = dict(data.get("texts", {}))

    @property
    def tasks(self) -> dict[str, TaskCalibration]:
        return self.sources["gt"]

    def for_task(self, text: str | None, source: str = "gt") -> tuple[str, TaskCalibration]:
        """The entry of the task ``text`` names (the pooled one for texts the file does not know) for a hand source;
        a source the file has no fit for uses the ground-truth one (recorded in the name)."""
        tasks = self.sources.get(source)
        used = source if tasks is not None else "gt"
        name = self.texts.get((text or "").strip().lower(), ALL_TASKS)
        return f"{name}, {used} fit", (tasks or self.sources["gt"])[name]

    def depth_scale(self, source: str, still: bool | None) -> float:
        scales = self.data["sources"].get(source, {}).get("depth_scale") or {}
        return float(scales.get("still" if still else "moving", scales.get(ALL_TASKS, 1.0)))

    def provenance(self) -> dict:
        """What the model records: the file (``shipped`` or its path), its sha256, and how it was fitted."""
        shipped = Path(self.path) == SHIPPED
        return {"file": "shipped" if shipped else self.path, "sha256": self.sha256,
                **{k: self.data[k] for k in ("format", "robot", "hand", "fitted_on", "command") if k in self.data}}


def _prior_ok(p: DepthPrior) -> bool:
    heights = [p.floor_m] + ([p.grasp_height_m] if p.grasp_height_m is not None else [])
    return all(math.isfinite(h) and abs(h) < 1 for h in heights) and 0 < p.close_below_m < 1 and abs(p.shift_frames) <= 20


def _profile(raw: dict | None) -> dict[int, np.ndarray] | None:
    return None if raw is None else {int(k): np.asarray(v, float) for k, v in raw.items()}


MAX_CALIBRATION_BYTES = 4 * 2**20  # the shipped file is 22 KB


def load_calibration(path: str | Path | None = None) -> Calibration:
    """The calibration of ``path`` (default: the shipped file); a clear error for a corrupt file or another rig."""
    path = Path(path) if path else SHIPPED
    if not path.is_file():
        raise ModelError(f"masquerade: calibration {path}: no such file (fit one with `python -m "
                         "h2r_bench.baselines.masquerade.calibrate`, or pass --model-arg retarget=rule)")
    from h2r_bench import safejson

    try:
        raw = safejson.read_capped(path, MAX_CALIBRATION_BYTES)  # a user's file: bounded before it is read
        data = safejson.loads(raw)
    except safejson.JSONProblems as err:
        raise ModelError(f"masquerade: calibration {path}: {err.problems[0].removeprefix('(file): ')}") from None
    except OSError as err:
        raise ModelError(f"masquerade: calibration {path}: cannot read it ({err.strerror})") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        got = data.get("format") if isinstance(data, dict) else type(data).__name__
        raise ModelError(f"masquerade: calibration {path}: format {got!r}, expected {FORMAT!r}")
    if data.get("robot") != ROBOT or data.get("hand") != HAND:
        raise ModelError(f"masquerade: calibration {path} is for robot {data.get('robot')!r} with hand keypoints "
                         f"{data.get('hand')!r}; this pipeline drives a {ROBOT!r} from {HAND!r} keypoints")
    try:
        cal = Calibration(data, path, "sha256:" + hashlib.sha256(raw).hexdigest())
        if "gt" not in cal.sources:
            raise ValueError("no 'gt' source")
        for name, entry in ((f"{src}:{n}", e) for src, tasks in cal.sources.items() for n, e in tasks.items()):
            if entry.offset.shape != (3,) or not np.all(np.isfinite(entry.offset)) or not math.isfinite(entry.yaw_offset) \
                    or not 0 < entry.close_below < 1 or abs(entry.shift) > 20 \
                    or entry.yaw_mode not in ("hand", "world") or entry.offset_mode not in ("hand", "world") \
                    or any(v.shape != (3,) or not np.all(np.isfinite(v)) for prof in (entry.close_offsets, entry.reopen_offsets)
                           if prof for v in prof.values()) \
                    or (entry.depth_prior is not None and not _prior_ok(entry.depth_prior)):
                raise ValueError(f"task {name!r} has out-of-range values")
        for src, tasks in cal.sources.items():
            if ALL_TASKS not in tasks:
                raise ValueError(f"source {src!r} has no {ALL_TASKS!r} entry (the fallback for unknown tasks)")
            for kind, scale in (data["sources"][src].get("depth_scale") or {}).items():
                if not 0.25 < float(scale) < 4:
                    raise ValueError(f"source {src!r}: depth scale {kind} = {scale} is out of range")
    except (KeyError, TypeError, ValueError) as err:
        raise ModelError(f"masquerade: calibration {path}: malformed ({err})") from None
    return cal


# --------------------------------------------------------------------------------------------------
# The hand's own measurements, shared by the fit and the retargeting: hand_frames, midpoints_and_apertures,
# hand_yaw, closed_from_aperture and transitions live in retarget.py (the lower module), imported above


def _wrap_half_turn(a: np.ndarray) -> np.ndarray:
    return (a + np.pi / 2) % np.pi - np.pi / 2


def circular_mean_half_turn(angles: np.ndarray) -> float:
    """Mean of angles defined modulo pi."""
    z = np.exp(2j * np.asarray(angles)).mean()
    return float(np.angle(z) / 2)


# --------------------------------------------------------------------------------------------------
# The fit


CLOSE_BEFORE, CLOSE_AFTER, REOPEN_AFTER = 10, 8, 8
CLOSE_TOLERANCE = 2  # frames: a closing rule "closes on time" within this of the recorded close


def clip_samples(kp3d, eef_pose, gripper, phases, fps: float) -> dict:
    """What one clip contributes: per-frame offsets and yaw differences in the holding window, apertures, states."""
    from h2r_bench.envs.geometry import mat_from_quat
    from h2r_bench.policy.kinematics import grip_yaw

    frames = hand_frames(kp3d)
    mid, aperture = midpoints_and_apertures(kp3d)
    t = np.arange(len(kp3d)) / fps
    holding = (t >= phases["contact"]) & (t <= phases["release"]) & np.isfinite(kp3d).all(axis=(1, 2))
    offsets = np.einsum("tji,tj->ti", frames, eef_pose[:, :3] - mid)[holding]  # H^T (q - p)
    world = eef_pose[:, :3] - mid  # q - p, in the world frame
    rec_yaw = np.array([grip_yaw(mat_from_quat(q)) for q in eef_pose[:, 3:7]])
    closed = np.asarray(gripper) < 0.07
    every = np.einsum("tji,tj->ti", frames, eef_pose[:, :3] - mid)  # H^T (q - p) in every frame
    close, reopen = transitions(closed)
    around: dict[str, dict] = {"hand": {}, "world": {}}
    finite = np.isfinite(every).all(axis=1)  # frames where the hand was seen
    for mode, values in (("hand", every), ("world", world)):
        if close is not None:
            around[mode]["close"] = {k: values[close + k] for k in range(-CLOSE_BEFORE, CLOSE_AFTER + 1)
                                     if 0 <= close + k < len(values) and finite[close + k]}
        if reopen is not None:
            around[mode]["reopen"] = {k: values[reopen + k] for k in range(0, REOPEN_AFTER + 1)
                                      if reopen + k < len(values) and finite[reopen + k]}
    return {"offsets": offsets, "offsets_world": world[holding], "yaw": _wrap_half_turn(rec_yaw - hand_yaw(frames))[holding],
            "world_yaw": rec_yaw[holding], "aperture": aperture, "closed": closed, "around": around,
            "recorded_close": close}  # None where the robot is closed from the start (``transitions``)


def fit_task(samples: list[dict], offset_modes: tuple[str, ...] = ("hand", "world")) -> tuple[dict, dict]:
    """One task's entry and its fit quality from its clips' samples; the offset's frame chosen among ``offset_modes``."""
    offsets = np.concatenate([s["offsets"] for s in samples])
    if len(offsets) == 0:
        raise ModelError("calibration: no frame where the hand holds the object was seen in this task's clips")
    # the offset in the hand's own frame, or in the world's where the hand's frame is too noisy to carry it
    # (an estimated hand's orientation): whichever leaves the smaller residual over the holding frames
    by_mode = {"hand": offsets, "world": np.concatenate([s["offsets_world"] for s in samples])}
    by_mode = {m: v for m, v in by_mode.items() if m in offset_modes}
    residual = {m: float(np.linalg.norm(v - v.mean(0), axis=1).mean()) for m, v in by_mode.items()}
    offset_mode = min(residual, key=residual.get)
    offsets = by_mode[offset_mode]
    offset = offsets.mean(0)
    fits = {}
    for mode, key in (("hand", "yaw"), ("world", "world_yaw")):
        values = np.concatenate([s[key] for s in samples])
        mean = circular_mean_half_turn(values)
        fits[mode] = (float(np.degrees(np.abs(_wrap_half_turn(values - mean)).mean())), mean)
    yaw_mode = min(fits, key=lambda m: fits[m][0])
    yaw = fits[yaw_mode][1]
    profiles = {}
    for event in ("close", "reopen"):
        having = [s["around"][offset_mode][event] for s in samples if event in s["around"][offset_mode]]
        if len(having) < len(samples) / 2:  # not this task's way (push, pull: closed from the start)
            profiles[event] = None
            continue
        ks = sorted({k for h in having for k in h})
        profiles[event] = {str(k): [round(float(v), 5) for v in np.mean([h[k] for h in having if k in h], axis=0)]
                           for k in ks if sum(k in h for h in having) >= len(having) / 2}
    # the closing rule: where most clips' robot closes during the clip (a grasp), the rule that closes within
    # CLOSE_TOLERANCE frames of it in the most clips (the grasp is decided there), frame agreement breaking ties;
    # elsewhere (closed from the start: push, pull) the frame agreement
    grasping = [s for s in samples if s["recorded_close"] is not None]
    timed = len(grasping) >= len(samples) / 2
    best, best_score = (-1.0, 0.0, 0), -1.0
    for shift in SHIFTS:
        for th in THRESHOLDS:  # an unseen frame (NaN aperture) reads as open
            rules = [closed_from_aperture(np.nan_to_num(s["aperture"], nan=np.inf), th, shift) for s in samples]
            agree = float(np.mean(np.concatenate([r == s["closed"] for r, s in zip(rules, samples)])))
            score = agree
            if timed:
                hits = [transitions(r)[0] for r, s in zip(rules, samples) if s["recorded_close"] is not None]
                score = np.mean([h is not None and abs(h - s["recorded_close"]) <= CLOSE_TOLERANCE
                                 for h, s in zip(hits, grasping)]) + 1e-3 * agree
            if score > best_score + 1e-12:
                best, best_score = (agree, float(th), int(shift)), score
    entry = {"offset_m": [round(float(v), 5) for v in offset], "offset_mode": offset_mode, "yaw_mode": yaw_mode, "yaw_offset_rad": round(yaw, 5),
             "close_below_m": best[1], "shift_frames": best[2], "close_offsets_m": profiles["close"],
             "reopen_offsets_m": profiles["reopen"]}
    quality = {"clips": len(samples), "holding_frames": int(len(offsets)),
               "offset_residual_cm": round(100 * float(np.linalg.norm(offsets - offset, axis=1).mean()), 2),
               "uncalibrated_offset_cm": round(100 * float(np.linalg.norm(offsets, axis=1).mean()), 2),
               "yaw_residual_deg": {m: round(r, 1) for m, (r, _) in fits.items()},
               "gripper_agreement": round(100 * best[0], 1),
               **({"close_within_tolerance": round(100 * float(best_score - 1e-3 * best[0]), 1)} if timed else {})}
    return entry, quality


def _fit_tasks(by_task: dict[str, list[dict]], offset_modes: tuple[str, ...] = ("hand", "world")) -> tuple[dict, dict]:
    tasks, quality = {}, {}
    for task in sorted(by_task):
        tasks[task], quality[task] = fit_task(by_task[task], offset_modes)
    tasks[ALL_TASKS], quality[ALL_TASKS] = fit_task([s for v in by_task.values() for s in v], offset_modes)
    return tasks, quality


FLOOR_PERCENTILE = 10  # the floor prior: this percentile of the train clips' lowest keypoint heights


def _collect_heights(into: dict[str, list[float]], kp: np.ndarray, close: int | None) -> None:
    """A ground-truth clip's grip height at the recorded close (its sample's ``recorded_close``) and its lowest
    keypoint, above the counter top."""
    from h2r_bench.envs.scene import COUNTER_TOP

    seen = np.isfinite(kp).all(axis=(1, 2))
    if not seen.any():
        return
    into["floor"].append(float(kp[seen][..., 2].min() - COUNTER_TOP))
    if close is not None and seen[close]:
        mid, _ = midpoints_and_apertures(kp[close:close + 1])
        into["grasp"].append(float(mid[0, 2] - COUNTER_TOP))


def _fit_estimated(estimated: list, heights: dict[str, dict[str, list[float]]]) -> dict:
    """The ``mediapipe`` source: depth scales, then (``depth``) each task's prior, then the retargeting fit on the
    hands placed by it. The prior's closing rule (which finds the anchor frame) is fitted on the smoothed, floored
    hands before the anchor; the retargeting's on the placed ones."""
    from h2r_bench.envs.scene import COUNTER_TOP
    from h2r_bench.protocol import PROTOCOL

    scales = {}
    for kind, still in (("still", True), ("moving", False)):
        ratios = [np.linalg.norm(g.mean(1) - c, axis=1) / np.linalg.norm(e.mean(1) - c, axis=1)
                  for task, st, e, c, _, g in estimated if st == still]
        ratios = np.concatenate(ratios) if ratios else np.array([])
        ratios = ratios[np.isfinite(ratios)]
        if len(ratios):
            scales[kind] = round(float(np.median(ratios)), 4)
    floors = {t: float(np.percentile(h["floor"], FLOOR_PERCENTILE)) for t, h in heights.items() if h["floor"]}
    floors[ALL_TASKS] = min(floors.values()) if floors else -1.0
    grasps = {t: float(np.median(h["grasp"])) for t, h in heights.items() if h["grasp"]}

    def placed(anchor_rules: dict | None) -> dict[str, list[dict]]:
        by_task: dict[str, list[dict]] = {}
        for task, still, est, cams, inputs, _ in estimated:
            scale = scales.get("still" if still else "moving", 1.0)
            rule = anchor_rules.get(task, anchor_rules[ALL_TASKS]) if anchor_rules else None
            prior = DepthPrior(grasps.get(task) if rule else None, floors.get(task, floors[ALL_TASKS]),
                               *(rule or (0.05, 0)))
            kp, _ = place_hand(est, cams, scale, prior, COUNTER_TOP)
            by_task.setdefault(task, []).append(clip_samples(kp, *inputs, PROTOCOL.fps))
        return by_task

    first, _ = _fit_tasks(placed(None))  # smoothed and floored: the closing rule that finds the anchor
    rules = {t: (e["close_below_m"], e["shift_frames"]) for t, e in first.items()}
    tasks, quality = _fit_tasks(placed(rules))
    for task, entry in tasks.items():
        entry["depth_prior"] = DepthPrior(grasps.get(task) if task != ALL_TASKS else None,
                                          floors.get(task, floors[ALL_TASKS]), *rules[task]).to_json()
    return {"depth_scale": scales, "depth": {"smooth_frames": SMOOTH_FRAMES, "surface": "the sim kitchen's counter top "
                                             f"(z = {COUNTER_TOP} m); none on other scenes (scale and smoothing only)"},
            "tasks": tasks, "quality": quality}


def fit(split_names: list[str], mediapipe_clips: int = 0, progress: bool = True) -> dict:
    """The calibration file's content, fitted on ``split_names`` (train splits): the ``gt`` source on every clip,
    the ``mediapipe`` source on the first ``mediapipe_clips`` clips of each split (0: not fitted)."""
    from tqdm import tqdm

    from h2r_bench.dataset.layout import load_extras
    from h2r_bench.dataset.loader import PairedClipLoader
    from h2r_bench.envs.tasks import TASKS
    from h2r_bench.protocol import PROTOCOL
    from h2r_bench.splits import resolve_split

    gt: dict[str, list[dict]] = {}
    heights: dict[str, dict[str, list[float]]] = {}  # task -> grip height at the recorded close, lowest keypoint
    estimated: list[tuple[str, bool, np.ndarray, np.ndarray, tuple, np.ndarray]] = []  # task, still, kp3d, camera, inputs, gt
    fitted_on = []
    hands = None
    for name in split_names:
        split = resolve_split(name)
        if not split.name.endswith("/train"):
            raise ModelError(f"--split {split.name}: the calibration is fitted on train splits only")
        fitted_on.append({"split": split.name, "manifest_hash": split.manifest_hash, "clips": len(split.clip_ids),
                          "mediapipe_clips": min(mediapipe_clips, len(split.clip_ids))})
        loader = PairedClipLoader(split.root, batch_size=1, with_labels=True)
        for i, batch in enumerate(tqdm(loader, desc=f"calibration samples of {split.name}", disable=not progress)):
            cid, meta = batch.clip_ids[0], batch.meta[0]
            labels = load_extras(split.root, cid, keys=("eef_pose", "gripper"))
            inputs = (labels["eef_pose"].astype(float), labels["gripper"], meta["phases"])
            kp = np.asarray(batch.labels[0]["hand_keypoints"][:, 0], float)  # slot 0: the right hand, the sim's only one
            kp[np.all(kp == 0, axis=(1, 2))] = np.nan
            sample = clip_samples(kp, *inputs, PROTOCOL.fps)
            gt.setdefault(meta["task_name"], []).append(sample)
            _collect_heights(heights.setdefault(meta["task_name"], {"grasp": [], "floor": []}), kp, sample["recorded_close"])
            if i < mediapipe_clips:
                from h2r_bench.baselines.masquerade.hands import MediaPipeHands, for_known_arms

                hands = hands or MediaPipeHands()
                calib = batch.calibration[0]
                track = for_known_arms(hands(batch.human[0].numpy(), calib, None), calib)[0].get("right")
                if track is not None and track.present.any():
                    cams = calib.poses(len(kp))[:, :3, 3]
                    estimated.append((meta["task_name"], bool(calib.is_still()), track.kp3d, cams, inputs, kp))
    # ground-truth keypoints: the offset stays in the hand's own frame (exact for them; the frame masquerade-gt-pose's
    # 66% exec SR was measured with); estimated hands choose (``fit_task``)
    sources = {"gt": dict(zip(("tasks", "quality"), _fit_tasks(gt, offset_modes=("hand",))))}
    if estimated:
        sources["mediapipe"] = _fit_estimated(estimated, heights)
    texts = {TASKS[t].text.strip().lower(): t for t in gt if t in TASKS}
    command = ("python -m h2r_bench.baselines.masquerade.calibrate " + " ".join(f"--split {n}" for n in split_names)
               + (f" --mediapipe-clips {mediapipe_clips}" if mediapipe_clips else ""))
    return {"format": FORMAT, "robot": ROBOT, "hand": HAND, "fitted_on": fitted_on, "command": command,
            "keypoints": {"gt": "ground-truth 3-D hand keypoints (observation.hand_keypoints)",
                          "mediapipe": "MediaPipe Hands 0.10.14 landmarks lifted by PnP, placed by the depth stage (depth.py)"},
            "sources": sources, "texts": texts}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--split", action="append", required=True, help="a train split (repeatable)")
    parser.add_argument("--out", type=Path, default=SHIPPED, help=f"calibration file (default {SHIPPED})")
    parser.add_argument("--mediapipe-clips", type=int, default=0,
                        help="fit the mediapipe source too, on the first N clips of each split (MediaPipe runs on them)")
    parser.add_argument("--no-progress", action="store_true")
    args = parser.parse_args(argv)
    from h2r_bench.atomic import write_json_atomic

    data = fit(args.split, args.mediapipe_clips, progress=not args.no_progress)
    write_json_atomic(args.out, data)
    for src, entry in data["sources"].items():
        print(f"source {src}: depth scale {entry.get('depth_scale')}")
        for task, q in entry["quality"].items():
            print(f"  {task:<12} {json.dumps(entry['tasks'][task])}  {json.dumps(q)}")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    import sys

    sys.exit(main())
