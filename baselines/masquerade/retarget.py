"""Stage 4, retarget: a hand's keypoints -> the Panda's grip-site target per frame.

* position: midpoint of the thumb tip and the index tip (where a parallel gripper holds things);
* orientation: the gripper's closing axis (grip-site x) along thumb tip -> index tip, its approach
  axis (grip-site z) from the knuckles toward the fingertips' midpoint, leaned toward straight down
  by ``down`` (0 = the hand's own, 1 = always top-down, as the sim's robot grasps);
* opening: the thumb-index distance less the fingertips' thickness, clipped to the Panda's 8 cm;
* smoothing: a centred moving average over ``smooth`` frames of the seen frames;
* lost frames: up to ``carry`` frames without a hand keep the last target (carry-forward); longer
  gaps hold it too but are counted as ``frames_held``; frames before the first sighting take the
  first target. Nothing is hidden: every such frame is counted.

That is the uncalibrated rule (``retarget=rule``). With a ``calibration`` (a
:class:`~h2r_bench.baselines.masquerade.calibrate.TaskCalibration`, the default), the grip site is moved by the
fitted offset in the hand's frame, the orientation is top-down at the hand's yaw plus the fitted yaw offset, and
the gripper is open (8 cm) or closed (0) by the fitted aperture threshold and shift (see ``calibrate``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

THUMB_TIP, INDEX_TIP, INDEX_MCP, MIDDLE_MCP, PINKY_MCP, WRIST = 4, 8, 5, 9, 17, 0
MAX_OPENING = 0.08
TIP_THICKNESS = 0.015


@dataclass
class GripperTargets:
    """Per frame: ``pos`` (T, 3), ``mat`` (T, 3, 3) grip-site frame, ``opening`` (T,) m; ``seen`` / ``carried`` / ``held``."""

    pos: np.ndarray
    mat: np.ndarray
    opening: np.ndarray
    seen: np.ndarray
    carried: np.ndarray
    held: np.ndarray


def _normalise(v: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.where(n > 1e-6, v / np.maximum(n, 1e-9), fallback)


def frame_from_hand(kp: np.ndarray, down: float) -> np.ndarray:
    """(3, 3) grip-site orientation (columns x, y, z) from one hand's 21 world keypoints."""
    closing = _normalise(kp[INDEX_TIP] - kp[THUMB_TIP], kp[INDEX_MCP] - kp[PINKY_MCP])
    knuckles = (kp[INDEX_MCP] + kp[MIDDLE_MCP] + kp[PINKY_MCP]) / 3.0
    tips = 0.5 * (kp[THUMB_TIP] + kp[INDEX_TIP])
    approach = _normalise(tips - 0.5 * (knuckles + kp[WRIST]), np.array([0.0, 0.0, -1.0]))
    approach = _normalise((1 - down) * approach + down * np.array([0.0, 0.0, -1.0]), np.array([0.0, 0.0, -1.0]))
    x = closing - approach * float(closing @ approach)
    if np.linalg.norm(x) < 1e-3:  # closing axis along the approach: take any horizontal axis
        x = np.cross(approach, [0.0, 0.0, 1.0]) if abs(approach[2]) < 0.99 else np.array([1.0, 0.0, 0.0])
    x = x / np.linalg.norm(x)
    y = np.cross(approach, x)
    return np.stack([x, y, approach], axis=1)


# The hand's own measurements, shared by the retargeting and the calibration fit (calibrate.py)


def hand_frames(kp3d: np.ndarray) -> np.ndarray:
    """(T, 3, 3) the hand's frame per frame (see calibrate.py's docstring); identity where not seen."""
    out = np.tile(np.eye(3), (len(kp3d), 1, 1))
    for t in range(len(kp3d)):
        if np.isfinite(kp3d[t]).all():
            out[t] = frame_from_hand(kp3d[t], down=0.0)
    return out


def midpoints_and_apertures(kp3d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return 0.5 * (kp3d[:, THUMB_TIP] + kp3d[:, INDEX_TIP]), np.linalg.norm(kp3d[:, THUMB_TIP] - kp3d[:, INDEX_TIP], axis=1)


def hand_yaw(frames: np.ndarray) -> np.ndarray:
    return np.arctan2(frames[:, 1, 0], frames[:, 0, 0])  # the closing axis (column x) in the horizontal plane


def closed_from_aperture(aperture: np.ndarray, close_below: float, shift: int) -> np.ndarray:
    """Closed where the aperture ``shift`` frames earlier (clamped to the clip) is below ``close_below``."""
    idx = np.clip(np.arange(len(aperture)) - shift, 0, len(aperture) - 1)
    return aperture[idx] < close_below


def transitions(closed: np.ndarray) -> tuple[int | None, int | None]:
    """(first closed frame after an open start, first open frame after it), None where there is none."""
    idx = np.flatnonzero(closed)
    if len(idx) == 0 or idx[0] < 2:
        return None, None
    close = int(idx[0])
    after = np.flatnonzero(~closed[close:])
    return close, (close + int(after[0]) if len(after) else None)


def _smooth(values: np.ndarray, seen: np.ndarray, width: int) -> np.ndarray:
    if width <= 1:
        return values
    out = values.copy()
    idx = np.flatnonzero(seen)
    half = width // 2
    for i in idx:
        near = idx[np.abs(idx - i) <= half]
        out[i] = values[near].mean(axis=0)
    return out


def retarget(kp3d: np.ndarray, down: float = 1.0, smooth: int = 3, carry: int = 4,
             calibration=None) -> GripperTargets | None:
    """Targets for one hand over a clip (``kp3d`` (T, 21, 3), NaN where not seen); None if never seen.
    ``calibration``: a fitted ``TaskCalibration`` (see the module docstring), or None for the rule."""
    num = len(kp3d)
    seen = np.isfinite(kp3d).all(axis=(1, 2))
    if not seen.any():
        return None
    pos = np.zeros((num, 3))
    mats = np.tile(np.eye(3), (num, 1, 1))
    opening = np.zeros(num)
    if calibration is not None:
        from h2r_bench.envs.geometry import rot_z
        from h2r_bench.envs.robot import DOWN

        frames = hand_frames(kp3d)
        mid, aperture = midpoints_and_apertures(kp3d)
        closed = closed_from_aperture(np.where(seen, aperture, np.inf), calibration.close_below, calibration.shift)
        yaw = hand_yaw(frames) + calibration.yaw_offset if calibration.yaw_mode == "hand" else \
            np.full(num, calibration.yaw_offset)
        in_hand = calibration.offset_mode == "hand"
        for t in np.flatnonzero(seen):
            pos[t] = mid[t] + (frames[t] @ calibration.offset if in_hand else calibration.offset)
            mats[t] = rot_z(yaw[t]) @ DOWN
            opening[t] = 0.0 if closed[t] else MAX_OPENING
        close, reopen = transitions(closed & seen)
        for event, profile in ((close, calibration.close_offsets), (reopen, calibration.reopen_offsets)):
            if event is None or not profile:
                continue
            for k, offset in profile.items():  # the approach onto the grasp, the lift away after the release
                t = event + k
                if 0 <= t < num and seen[t] and (event == reopen or reopen is None or t < reopen):
                    pos[t] = mid[t] + (frames[t] @ offset if in_hand else offset)
    for t in np.flatnonzero(seen) if calibration is None else ():
        kp = kp3d[t]
        pos[t] = 0.5 * (kp[THUMB_TIP] + kp[INDEX_TIP])
        mats[t] = frame_from_hand(kp, down)
        opening[t] = np.clip(np.linalg.norm(kp[THUMB_TIP] - kp[INDEX_TIP]) - TIP_THICKNESS, 0.0, MAX_OPENING)
    pos = _smooth(pos, seen, smooth)
    opening = _smooth(opening, seen, smooth)
    smoothed = _smooth(mats.reshape(num, 9), seen, smooth).reshape(num, 3, 3)
    for t in np.flatnonzero(seen):  # back to a rotation after averaging
        u, _, vt = np.linalg.svd(smoothed[t])
        mats[t] = u @ vt if np.linalg.det(u @ vt) > 0 else mats[t]
    carried = np.zeros(num, bool)
    held = np.zeros(num, bool)
    first = int(np.flatnonzero(seen)[0])
    last, gap = first, 0
    for t in range(num):
        if seen[t]:
            last, gap = t, 0
            continue
        source = first if t < first else last
        gap += 1
        pos[t], mats[t], opening[t] = pos[source], mats[source], opening[source]
        if t > first and gap <= carry:
            carried[t] = True
        else:
            held[t] = True
    return GripperTargets(pos, mats, opening, seen, carried, held)
