"""What goes to the API (mp4 / png bytes) and what comes back (an mp4 checked against the protocol)."""

from __future__ import annotations

import io
import tempfile
from pathlib import Path

import numpy as np

from h2r_bench.errors import EditAPIError, TooShortError, VideoError
from h2r_bench.protocol import PROTOCOL, ClipSpec, clip_starts, conform_clip


def video_bytes(frames: np.ndarray, fps: int = PROTOCOL.fps) -> bytes:
    """(T, H, W, 3) uint8 as a standard H.264 yuv420p mp4 (what editing APIs accept)."""
    from h2r_bench.video import write_video

    with tempfile.TemporaryDirectory(prefix="h2r-edit-") as tmp:
        path = write_video(Path(tmp) / "clip.mp4", np.ascontiguousarray(frames), fps=fps, lossless=False)
        return path.read_bytes()


def mask_bytes(mask: np.ndarray, fps: int = PROTOCOL.fps) -> bytes:
    """(T, H, W) bool as a white-on-black mp4."""
    frames = np.repeat((np.asarray(mask, dtype=bool)[..., None] * 255).astype(np.uint8), 3, axis=-1)
    return video_bytes(frames, fps)


def png_bytes(image: np.ndarray) -> bytes:
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(image)).save(buf, format="PNG")
    return buf.getvalue()


def decode_result(data: bytes, conform: bool = True, spec: ClipSpec = PROTOCOL) -> tuple[np.ndarray, bool]:
    """The returned mp4 as a protocol clip, and whether it had to be conformed.

    A file that does not decode, or (with ``conform=False``) is not exactly the protocol's 41 x 224 x 416,
    or is too short to yield a clip, is refused with the reason.
    """
    from h2r_bench.video import read_video

    with tempfile.TemporaryDirectory(prefix="h2r-edit-") as tmp:
        path = Path(tmp) / "result.mp4"
        path.write_bytes(data)
        try:
            frames, times = read_video(path)
        except VideoError as err:
            raise EditAPIError(f"returned video refused: {err.reason} ({len(data)} bytes)") from None
    if frames.shape == spec.clip_shape:
        return frames, False
    got = f"{len(frames)} frames of {frames.shape[2]}x{frames.shape[1]}"
    if not conform:
        raise EditAPIError(f"returned video refused: {got}, the protocol needs {spec.num_frames} frames of "
                           f"{spec.width}x{spec.height} (model option conform=true resamples it)")
    try:
        start = clip_starts(times - times[0], spec, max_clips=1, source="returned video")[0]
    except TooShortError as err:
        raise EditAPIError(f"returned video refused: {got}, {err.reason}") from None
    return conform_clip(frames, times - times[0], start, spec), True
