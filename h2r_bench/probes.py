"""Broken videos on purpose: the probes that test whether a metric, or the board's rule, can tell a method from junk.

A probe turns one clip's reference robot video into a video that must rank below every real method: it keeps the
robot's appearance but loses the task (``still``, ``frozen``, ``reversed``, ``shuffled``), loses the robot
(``black``, ``grey``, ``noise``, ``flashing``), or only blurs it (``blur``: the motion is still there, a dose of
image damage rather than a broken video). ``ground-truth --model-arg alter=NAME`` makes them in a run;
:func:`other_clip` pairs each clip with another clip of the same task for the probes that show *another clip's*
robot (``scripts/validity_table.py`` writes those). A metric that ranks one of these above a real method is a bug
(docs/metrics.md).
"""

from __future__ import annotations

import numpy as np

PROBES: dict[str, str] = {
    "reversed": "played backwards",
    "shuffled": "its frames in a random order (seeded per clip)",
    "still": "frame 0 held for every frame",
    "frozen": "held still from the middle frame on",
    "blur": "Gaussian blur, sigma 4 px (the motion stays: image damage, not a broken video)",
    "noise": "uniform noise in every pixel, no video at all (seeded per clip)",
    "black": "all black",
    "grey": "one grey (128) frame throughout",
    "flashing": "black and white frames in turn",
}
BLUR_SIGMA_PX = 4.0


def alter(video: np.ndarray, probe: str, seed: int = 0) -> np.ndarray:
    """``video`` (T, H, W, 3) uint8 broken as ``probe`` (a key of :data:`PROBES`); a new array."""
    if probe not in PROBES:
        raise ValueError(f"unknown probe {probe!r}; known: {', '.join(PROBES)}")
    video = np.asarray(video)
    num = len(video)
    if probe == "reversed":
        return video[::-1].copy()
    if probe == "shuffled":
        return video[np.random.default_rng(seed).permutation(num)]
    if probe == "still":
        return np.repeat(video[:1], num, axis=0)
    if probe == "frozen":
        half = num // 2
        return np.concatenate([video[:half], np.repeat(video[half:half + 1], num - half, axis=0)])
    if probe == "blur":
        import cv2

        return np.stack([cv2.GaussianBlur(f, (0, 0), BLUR_SIGMA_PX) for f in video])
    if probe == "noise":
        return np.random.default_rng(seed).integers(0, 256, video.shape, dtype=np.uint8)
    if probe == "black":
        return np.zeros_like(video)
    if probe == "grey":
        return np.full_like(video, 128)
    out = np.zeros_like(video)  # flashing
    out[1::2] = 255
    return out


def other_clip(clip_ids: list[str], tasks: list[str]) -> dict[str, str]:
    """Each clip -> the next clip of the same task in ``clip_ids`` order (cyclic), or the next clip at all where its
    task has one clip: the robot of *another* clip, in as similar a scene as the split has."""
    if len(clip_ids) < 2:
        raise ValueError("another clip's video needs a split of at least two clips")
    out = {}
    for i, (cid, task) in enumerate(zip(clip_ids, tasks, strict=True)):
        same = [c for c, t in zip(clip_ids, tasks, strict=True) if t == task]
        out[cid] = same[(same.index(cid) + 1) % len(same)] if len(same) > 1 else clip_ids[(i + 1) % len(clip_ids)]
    return out
