"""`PairedClip`: one human/robot clip pair in memory, the unit every source produces and the writer stores."""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from h2r_bench.protocol import PROTOCOL, ClipSpec

# Clip ids become file names (`<clip_id>.mp4`): letters, digits, '.', '_', '-' only, no leading dot.
CLIP_ID_PATTERN = re.compile(r"^[A-Za-z0-9_-][A-Za-z0-9._-]{0,127}$")


def check_clip_id(clip_id: str) -> str:
    """Return ``clip_id`` if it is a safe file stem, else raise ValueError (rejects path traversal)."""
    if not isinstance(clip_id, str) or not CLIP_ID_PATTERN.match(clip_id) or ".." in clip_id:
        raise ValueError(
            f"clip id {clip_id!r} is not allowed: use 1-128 characters of letters, digits, '.', '_' or '-', "
            "not starting with '.' and without '..'"
        )
    return clip_id


@dataclass
class PairedClip:
    """A protocol clip pair with its labels.

    ``human`` / ``robot``: (T, H, W, 3) uint8 RGB at the protocol shape. Optional per-frame arrays:
    ``state`` (T, D) float32 (end-effector position, quaternion, gripper where known), ``action``
    (T, A) float32, ``hand_keypoints`` (T, 2, 21, 3) float32 in MediaPipe order. ``meta`` is
    JSON-serialisable per-clip metadata (source, scene / kitchen id, seen/unseen, seed, success...).
    ``extras`` holds further per-clip arrays (masks, 2-D keypoints, object poses) stored beside the
    LeRobot files as ``.npz``.
    """

    clip_id: str
    task: str
    human: np.ndarray
    robot: np.ndarray | None  # None in a human-only split (``data convert epic``; ``synth`` adds robots)
    state: np.ndarray | None = None
    action: np.ndarray | None = None
    hand_keypoints: np.ndarray | None = None
    meta: dict[str, Any] = field(default_factory=dict)
    extras: dict[str, np.ndarray] = field(default_factory=dict)

    def validate(self, spec: ClipSpec = PROTOCOL) -> None:
        """Raise ValueError naming the clip and the field that breaks the protocol."""
        check_clip_id(self.clip_id)
        for name in ("human", "robot"):
            video = getattr(self, name)
            if video is None and name == "robot":
                continue
            if video.shape != spec.clip_shape or video.dtype != np.uint8:
                raise ValueError(
                    f"clip {self.clip_id}: {name} video must be {spec.clip_shape} uint8, got {video.shape} {video.dtype}"
                )
        for name, tail in (("state", None), ("action", None), ("hand_keypoints", (2, 21, 3))):
            array = getattr(self, name)
            if array is None:
                continue
            if len(array) != spec.num_frames or (tail is not None and array.shape[1:] != tail):
                raise ValueError(f"clip {self.clip_id}: {name} has shape {array.shape}, expected ({spec.num_frames}, ...)")
        if not self.task:
            raise ValueError(f"clip {self.clip_id}: task text is empty")
