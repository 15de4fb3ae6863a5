"""Camera rigs (a fixed third-person camera, a moving egocentric one) and pinhole projection.

Both rigs give one pose per frame; the human and the robot video of a clip use the same poses.
The egocentric rig is a head behind the robot's base (where the person stands) that sways and
turns to follow what the person looks at.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from h2r_bench.calibration import camera_to_row
from h2r_bench.envs.geometry import look_at, rot_z
from h2r_bench.envs.scene import COUNTER_TOP

CAMERAS = ("fixed", "egocentric")
FIXED_EYE = np.array([0.24, 0.74, 1.32])
FIXED_TARGET = np.array([-0.16, -0.02, COUNTER_TOP + 0.1])
FIXED_FOVY = 48.0
HEAD = np.array([-0.44, -0.42, 1.38])
EGO_FOVY = 58.0


@dataclass
class CameraTrack:
    """Per-frame camera poses: ``pos`` (T, 3), ``mat`` (T, 3, 3) MuJoCo camera frames; ``fovy`` degrees."""

    pos: np.ndarray
    mat: np.ndarray
    fovy: float

    def as_array(self) -> np.ndarray:
        """(T, 12): position then the row-major 3x3 orientation, for storing beside a clip."""
        return camera_to_row(self.pos, self.mat).astype(np.float32)


def fixed_track(rng: np.random.Generator, num_frames: int) -> CameraTrack:
    """A still camera in front of the counter, looking at the robot's workspace (a little jitter per clip)."""
    eye = FIXED_EYE + rng.uniform(-0.03, 0.03, 3)
    target = FIXED_TARGET + rng.uniform(-0.02, 0.02, 3)
    mat = look_at(eye, target)
    return CameraTrack(np.repeat(eye[None], num_frames, 0), np.repeat(mat[None], num_frames, 0), FIXED_FOVY)


def ego_track(rng: np.random.Generator, focus: np.ndarray, fps: float) -> CameraTrack:
    """A head camera that sways, leans and turns to follow ``focus`` (T, 3), smoothed like a head would."""
    num = len(focus)
    t = np.arange(num) / fps
    head0 = HEAD + rng.uniform(-0.04, 0.04, 3)
    freq = rng.uniform(0.25, 0.6, 3)
    phase = rng.uniform(0, 2 * np.pi, 3)
    amp = np.array([0.015, 0.02, 0.012])
    smooth = np.empty_like(focus)
    smooth[0] = focus[0]
    for k in range(1, num):
        smooth[k] = smooth[k - 1] + 0.25 * (focus[k] - smooth[k - 1])
    center = np.array([0.0, 0.0, COUNTER_TOP])
    gaze = 0.85 * smooth + 0.15 * center
    roll_amp, roll_phase = rng.uniform(0.01, 0.04), rng.uniform(0, 2 * np.pi)
    pos = np.empty((num, 3))
    mat = np.empty((num, 3, 3))
    for k in range(num):
        lean = 0.12 * (smooth[k] - smooth[0]) * np.array([1.0, 1.0, 0.0])
        pos[k] = head0 + amp * np.sin(2 * np.pi * freq * t[k] + phase) + lean
        base = look_at(pos[k], gaze[k])
        roll = roll_amp * np.sin(2 * np.pi * 0.3 * t[k] + roll_phase)
        mat[k] = base @ rot_z(roll)
    return CameraTrack(pos, mat, EGO_FOVY)


def project(points: np.ndarray, pos: np.ndarray, mat: np.ndarray, fovy: float, width: int, height: int) -> np.ndarray:
    """Pixel coordinates (..., 2) (x right, y down, pixel centres at +0.5) of world ``points`` (..., 3)."""
    # camera frame: x right, y up, looking along -z; pos (..., 3) and mat (..., 3, 3) broadcast with points
    cam = np.einsum("...i,...ij->...j", np.asarray(points) - pos, mat)
    focal = 0.5 * height / np.tan(np.deg2rad(fovy) / 2)
    depth = np.maximum(-cam[..., 2], 1e-6)
    u = 0.5 * width + focal * cam[..., 0] / depth
    v = 0.5 * height - focal * cam[..., 1] / depth
    return np.stack([u, v], axis=-1)
