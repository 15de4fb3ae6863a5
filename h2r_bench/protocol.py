"""The clip protocol: 41 frames at 8 FPS, 416 x 224 (W x H), RGB uint8.

Everything that enters the benchmark is brought to this shape here:

* **time**: a clip's frame ``k`` shows the scene at ``start + k / fps``; it is taken from the source
  frame whose timestamp is nearest to that time (ties go to the earlier frame). No blending, so a
  clip frame is always a real source frame.
* **space**: aspect-preserving resize so that the frame covers 416 x 224, then a center crop.
  Downscaling uses OpenCV's area interpolation (anti-aliased), upscaling bilinear.
* **long episodes** are split into as many non-overlapping clips as fit, their start times spread
  at equal intervals from the first to the last source timestamp.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Literal

import cv2
import numpy as np

from h2r_bench.errors import TooShortError

ChannelOrder = Literal["rgb", "bgr"]


@dataclass(frozen=True)
class ClipSpec:
    """Shape of one protocol clip."""

    num_frames: int = 41
    fps: int = 8
    width: int = 416
    height: int = 224

    @property
    def span_s(self) -> float:
        """Seconds between the first and the last frame of a clip."""
        return (self.num_frames - 1) / self.fps

    @property
    def frame_shape(self) -> tuple[int, int, int]:
        return (self.height, self.width, 3)

    @property
    def clip_shape(self) -> tuple[int, int, int, int]:
        return (self.num_frames, self.height, self.width, 3)

    def frame_times(self, start: float = 0.0) -> np.ndarray:
        """Times (s) of the clip's frames when the clip starts at ``start``."""
        return start + np.arange(self.num_frames, dtype=np.float64) / self.fps

    def to_dict(self) -> dict:
        return asdict(self)


PROTOCOL = ClipSpec()

# A clip time may lie this many source frame periods past the last source frame and still be served.
_END_TOLERANCE_FRAMES = 0.5


def clip_seed(seed: int, clip_id: str) -> int:
    """Per-clip seed of a run (``h2r-bench run --seed``) and of ``leaderboard verify --rerun``: independent of
    batch size, sharding and resume."""
    return int.from_bytes(hashlib.sha256(f"{seed}:{clip_id}".encode()).digest()[:4], "little")


def as_rgb(frames: np.ndarray, channel_order: ChannelOrder) -> np.ndarray:
    """Return ``frames`` (..., 3) in RGB order; BGR is flipped, RGB returned as is."""
    if channel_order == "rgb":
        return frames
    if channel_order == "bgr":
        return frames[..., ::-1]
    raise ValueError(f"channel_order must be 'rgb' or 'bgr', got {channel_order!r}")


def source_period(timestamps: np.ndarray) -> float:
    """Median spacing of source timestamps (s)."""
    if len(timestamps) < 2:
        return 0.0
    return float(np.median(np.diff(timestamps)))


def nearest_indices(timestamps: np.ndarray, times: np.ndarray) -> np.ndarray:
    """Index of the source frame nearest to each time in ``times`` (ties: the earlier frame).

    ``timestamps`` must be non-decreasing.
    """
    timestamps = np.asarray(timestamps, dtype=np.float64)
    right = np.searchsorted(timestamps, times, side="left").clip(0, len(timestamps) - 1)
    left = (right - 1).clip(0, len(timestamps) - 1)
    # Equal distances up to float rounding count as a tie, which goes to the earlier frame.
    take_left = np.abs(times - timestamps[left]) <= np.abs(timestamps[right] - times) + 1e-9
    return np.where(take_left, left, right)


def clip_starts(
    timestamps: np.ndarray, spec: ClipSpec = PROTOCOL, max_clips: int | None = None, source: str | Path = "<frames>"
) -> list[float]:
    """Start times of the clips a source with these timestamps yields.

    Raises :class:`TooShortError` when the source cannot yield one clip.
    """
    timestamps = np.asarray(timestamps, dtype=np.float64)
    if timestamps.ndim != 1 or len(timestamps) == 0:
        raise TooShortError(source, "no frames")
    if np.any(np.diff(timestamps) < 0):
        raise TooShortError(source, "timestamps are not in increasing order")
    first, last = float(timestamps[0]), float(timestamps[-1])
    slack = _END_TOLERANCE_FRAMES * source_period(timestamps)
    duration = last - first
    if duration + slack < spec.span_s:
        raise TooShortError(
            source,
            f"lasts {duration:.2f} s ({len(timestamps)} frames), a clip needs {spec.span_s:.2f} s "
            f"({spec.num_frames} frames at {spec.fps} FPS)",
        )
    # Clips take num_frames / fps seconds each when laid end to end without sharing a frame.
    count = max(1, math.floor((duration + slack + 1.0 / spec.fps) / (spec.num_frames / spec.fps)))
    if max_clips is not None:
        count = min(count, max_clips)
    if count == 1:
        return [first]
    room = max(0.0, duration - spec.span_s)
    return [first + i * room / (count - 1) for i in range(count)]


def resize_cover_crop(frames: np.ndarray, width: int, height: int) -> np.ndarray:
    """Aspect-preserving resize so the frames cover ``width x height``, then a center crop.

    ``frames`` is (T, H, W, 3) or (H, W, 3) uint8.
    """
    single = frames.ndim == 3
    batch = frames[None] if single else frames
    h, w = batch.shape[1:3]
    if (h, w) == (height, width):
        return frames
    scale = max(width / w, height / h)
    new_w, new_h = max(width, math.ceil(w * scale - 1e-9)), max(height, math.ceil(h * scale - 1e-9))
    interp = cv2.INTER_AREA if scale < 1.0 else cv2.INTER_LINEAR
    x0, y0 = (new_w - width) // 2, (new_h - height) // 2
    out = np.empty((len(batch), height, width, 3), dtype=np.uint8)
    for i, frame in enumerate(batch):
        resized = cv2.resize(np.ascontiguousarray(frame), (new_w, new_h), interpolation=interp)
        out[i] = resized[y0 : y0 + height, x0 : x0 + width]
    return out[0] if single else out


def clip_indices(timestamps: np.ndarray, start: float, spec: ClipSpec = PROTOCOL) -> np.ndarray:
    """Source frame index of each frame of the clip starting at ``start``."""
    return nearest_indices(timestamps, spec.frame_times(start))


def conform_picked(frames: np.ndarray, spec: ClipSpec = PROTOCOL, channel_order: ChannelOrder = "rgb") -> np.ndarray:
    """Already-picked clip frames (T, h, w, 3) to the protocol's RGB size."""
    return np.ascontiguousarray(resize_cover_crop(as_rgb(np.asarray(frames), channel_order), spec.width, spec.height))


def conform_clip(
    frames: np.ndarray,
    timestamps: np.ndarray,
    start: float,
    spec: ClipSpec = PROTOCOL,
    channel_order: ChannelOrder = "rgb",
) -> np.ndarray:
    """One protocol clip (T, H, W, 3) uint8 RGB from source frames starting at time ``start``."""
    return conform_picked(np.asarray(frames)[clip_indices(timestamps, start, spec)], spec, channel_order)


def conform_frames(
    frames: np.ndarray,
    fps: float,
    spec: ClipSpec = PROTOCOL,
    channel_order: ChannelOrder = "rgb",
    source: str | Path = "<frames>",
) -> np.ndarray:
    """First protocol clip of a video given as frames at a constant ``fps``."""
    timestamps = np.arange(len(frames), dtype=np.float64) / float(fps)
    start = clip_starts(timestamps, spec, max_clips=1, source=source)[0]
    return conform_clip(frames, timestamps, start, spec, channel_order)
