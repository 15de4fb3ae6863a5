"""Synthetic sources whose frames encode their own index: plain helpers with one home.

Test modules import them as ``from synthetic_sources import ...`` (``tests/`` is on ``sys.path`` through the root
conftest), never ``from conftest import ...``: several folders have a ``conftest.py``, and which one the module
name ``conftest`` means depends on which folder pytest collected last.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

BITS = 9  # frame index encoded as 9 black/white bars across the frame, robust to lossy coding


def barcode_frame(index: int, height: int = 240, width: int = 426, color: tuple[int, int, int] | None = None) -> np.ndarray:
    """A frame whose top half encodes ``index`` in binary bars; the bottom half is ``color`` (or gray)."""
    frame = np.zeros((height, width, 3), np.uint8)
    bar = width // BITS
    for bit in range(BITS):
        if index >> bit & 1:
            frame[: height // 2, bit * bar : (bit + 1) * bar] = 255
    frame[height // 2 :] = color if color is not None else (128, 128, 128)
    return frame


def read_barcode(frame: np.ndarray) -> int:
    """Inverse of `barcode_frame` on a (possibly resized, cropped, lossy) frame, reading bar centres."""
    h, w = frame.shape[:2]
    top = frame[: h // 2].mean(axis=2)
    scale = max(w / 426, 224 / 240) if w != 426 else 1.0  # 426x240 -> 416x224: resize by 416/426, crop rows only
    value = 0
    bar = 426 // BITS
    for bit in range(BITS):
        centre = int((bit + 0.5) * bar * scale)
        if top[h // 8 : 3 * h // 8, max(0, centre - 3) : centre + 3].mean() > 127:
            value |= 1 << bit
    return value


def write_h2r_episode(
    path: Path, num_frames: int = 160, fps: float = 30.0, jitter: float = 0.0, seed: int = 0,
    bgr_bottom: tuple[int, int, int] = (255, 0, 0), robot_frames: int | None = None, drop: tuple[str, ...] = (),
) -> Path:
    """An H&R-style HDF5 episode: BGR frames encoding their index, timestamps in seconds."""
    import h5py

    rng = np.random.default_rng(seed)
    human = np.stack([barcode_frame(i, color=bgr_bottom) for i in range(num_frames)])
    robot = np.stack([barcode_frame(i, color=(0, 0, 255)) for i in range(robot_frames or num_frames)])
    ts = np.arange(num_frames) / fps + (rng.uniform(-jitter, jitter, num_frames) if jitter else 0)
    ts[0] = 0.0
    path.parent.mkdir(parents=True, exist_ok=True)
    with h5py.File(path, "w") as f:
        if "human" not in drop:
            f["cam_data/human_camera"] = human
        if "robot" not in drop:
            f["cam_data/robot_camera"] = robot
        f["end_position"] = np.stack([np.arange(num_frames), np.zeros(num_frames), np.ones(num_frames)], 1).astype(np.float32)
        f["gripper_state"] = (np.arange(num_frames) % 2).astype(np.float32)
        f["action"] = np.zeros((num_frames, 7), np.float32)
        f["timestamp"] = ts + 1000.0  # absolute clock; the converter makes it relative
    return path
