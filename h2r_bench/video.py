"""Video read/write with PyAV.

Reading returns RGB uint8 frames and their presentation timestamps in seconds. A file that cannot
be opened, holds no video stream, decodes to nothing, stops before the frame count its container
declares, or would decode to more than ``max_bytes`` (checked from the container before decoding)
raises :class:`VideoError` naming the file: never a hang, never a silent black clip, never a
decompression bomb.

Predictions are written losslessly (H.264 RGB at qp 0 where the encoder exists) so that a model
returning the reference video scores exactly MSE 0; every write goes to a temporary name first.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path

import av
import numpy as np

from h2r_bench.errors import VideoError
from h2r_bench.logs import ffmpeg_silenced, quiet_ffmpeg

quiet_ffmpeg()  # FFmpeg's informational lines ("moving the moov atom") are noise; errors go through logging
MAX_DECODED_BYTES = 1 << 30  # what read_video may hold: about 180 frames of 1920x1080, 3,800 of 416x224


@dataclass(frozen=True)
class VideoInfo:
    path: Path
    num_frames: int
    fps: float
    width: int
    height: int
    codec: str


def _open(path: str | Path) -> av.container.InputContainer:
    path = Path(path)
    if not path.is_file():
        raise VideoError(path, "no such file")
    if path.stat().st_size == 0:
        raise VideoError(path, "file is empty")
    quiet_ffmpeg()  # lerobot may have handed FFmpeg its own terminal output back
    try:
        with ffmpeg_silenced():  # the error below quotes FFmpeg's last line; no raw copy of it above
            container = av.open(str(path), mode="r")
    except (av.error.FFmpegError, OSError, ValueError) as err:
        raise VideoError(path, f"cannot be opened as a video ({err})") from err
    if not container.streams.video:
        container.close()
        raise VideoError(path, "holds no video stream")
    return container


def probe_video(path: str | Path) -> VideoInfo:
    """Frame count, fps, size and codec from the container (no decoding)."""
    with _open(path) as container:
        stream = container.streams.video[0]
        rate = stream.average_rate or stream.guessed_rate or 0
        frames = stream.frames
        if not frames and stream.duration is not None and rate:
            frames = round(float(stream.duration * stream.time_base) * float(rate))
        return VideoInfo(Path(path), int(frames), float(rate), stream.width, stream.height, stream.codec_context.name)


def iter_frames(path: str | Path, threads: int | None = None) -> Iterator[tuple[float, np.ndarray]]:
    """Yield ``(timestamp_s, rgb_frame)`` of every frame, in presentation order."""
    with RangeReader(path, threads=threads) as reader:
        yield from reader.frames_from(0.0)


class RangeReader:
    """Serves frame ranges of one file in increasing time order from a single decoding pass.

    A range that starts behind the current position, or far ahead of it, seeks; otherwise decoding
    simply goes on, so reading every clip of a LeRobot video file costs one sequential decode.
    """

    SEEK_AHEAD_S = 2.0

    def __init__(self, path: str | Path, threads: int | None = None):
        """``threads``: decoder threads (``None``: FFmpeg's choice, one per core; the evaluator's
        prefetch workers pass 1 so that decoding keeps to its share of the cores)."""
        self.path = Path(path)
        self._container = _open(self.path)
        self._stream = self._container.streams.video[0]
        self._stream.thread_type = "AUTO"
        if threads:
            self._stream.codec_context.thread_count = int(threads)
        self._frames: Iterator[tuple[float, np.ndarray]] | None = None
        self._pending: tuple[float, np.ndarray] | None = None
        self._position = 0.0
        self._started = False  # whether the container has decoded anything (then a read from 0 must seek back)

    def _decoded(self, start_s: float) -> Iterator[tuple[float, av.VideoFrame]]:
        """Decoded frames (not yet converted to RGB) from the keyframe at or before ``start_s``."""
        time_base = float(self._stream.time_base)  # float arithmetic, not Fractions, per frame
        try:
            with ffmpeg_silenced():  # FFmpeg's complaints about a broken stream: quoted by the VideoError, not printed
                if start_s > 0 or self._started:
                    self._container.seek(int(start_s / self._stream.time_base), stream=self._stream, backward=True,
                                         any_frame=False)
                self._started = True
                frames = self._container.decode(self._stream)
            while True:
                with ffmpeg_silenced():  # per frame: the caller's code between frames keeps its own log lines
                    frame = next(frames, None)
                if frame is None:
                    return
                if frame.pts is not None:
                    yield frame.pts * time_base, frame
        except av.error.FFmpegError as err:
            raise VideoError(self.path, f"decoding failed ({err})") from err

    def frames_from(self, start_s: float) -> Iterator[tuple[float, np.ndarray]]:
        """Decode forward from the keyframe at or before ``start_s`` (one sequential pass)."""
        for t, frame in self._decoded(start_s):
            yield t, frame.to_ndarray(format="rgb24")

    def _in_range(self, start_s: float, end_s: float) -> Iterator[av.VideoFrame]:
        eps = 1e-4
        if self._frames is None or start_s < self._position - eps or start_s > self._position + self.SEEK_AHEAD_S:
            self._frames, self._pending = self._decoded(start_s), None
        while True:
            item = self._pending or next(self._frames, None)
            self._pending = None
            if item is None:
                return
            t, frame = item
            self._position = t
            if t < start_s - eps:
                continue  # frames before the range are decoded but never converted to RGB
            if t > end_s + eps:
                self._pending = item
                return
            yield frame

    def read(self, start_s: float, end_s: float) -> list[np.ndarray]:
        """Frames with timestamps in [start_s, end_s]."""
        return [frame.to_ndarray(format="rgb24") for frame in self._in_range(start_s, end_s)]

    def read_array(self, start_s: float, end_s: float, capacity: int) -> tuple[np.ndarray, int]:
        """Frames in [start_s, end_s] converted straight into one ``(n, H, W, 3)`` array (no list, no stack).

        At most ``capacity`` frames are kept; returns the array and how many frames the range held.
        """
        out, count = None, 0
        for frame in self._in_range(start_s, end_s):
            if count < capacity:
                rgb = frame.to_ndarray(format="rgb24")
                if out is None:
                    out = np.empty((capacity, *rgb.shape), np.uint8)
                out[count] = rgb
            count += 1
        if out is None:
            return np.zeros((0, self._stream.height, self._stream.width, 3), np.uint8), 0
        return out[: min(count, capacity)], count

    def close(self) -> None:
        self._container.close()

    def __enter__(self) -> RangeReader:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _size(n: float) -> str:
    return f"{n / 2**30:.2f} GiB" if n >= 2**30 else f"{n / 2**20:.1f} MiB"


def read_video(path: str | Path, threads: int | None = None,
               max_bytes: int = MAX_DECODED_BYTES) -> tuple[np.ndarray, np.ndarray]:
    """All frames (T, H, W, 3) uint8 RGB and their timestamps (T,) in seconds.

    Probe before decoding: frames x W x H x 3 from the container must fit ``max_bytes`` (a 15 KB file can
    hold 240 frames of 1920x1080, 1.5 GB decoded), and decoding stops there too, in case the container
    understates its frames or a frame changes size mid-stream. Frames go straight into one array."""
    path = Path(path)
    info = probe_video(path)
    frame_bytes = info.width * info.height * 3
    if frame_bytes <= 0:
        raise VideoError(path, f"its container declares a frame size of {info.width}x{info.height}")
    declared = info.num_frames
    if declared * frame_bytes > max_bytes or frame_bytes > max_bytes:
        raise VideoError(path, f"holds {declared} frames of {info.width}x{info.height}, {_size(declared * frame_bytes)} "
                         f"decoded, over the limit of {_size(max_bytes)}; refused before decoding")
    out = np.empty((declared, info.height, info.width, 3), np.uint8) if declared else None
    extra: list[np.ndarray] = []
    times: list[float] = []
    for t, frame in iter_frames(path, threads=threads):
        if frame.shape[:2] != (info.height, info.width):
            raise VideoError(path, f"a frame of {frame.shape[1]}x{frame.shape[0]} in a stream of "
                             f"{info.width}x{info.height}; refused")
        if (len(times) + 1) * frame_bytes > max_bytes:
            raise VideoError(path, f"decodes to more than {len(times)} frames of {info.width}x{info.height} (its "
                             f"container declares {declared}), over the limit of {_size(max_bytes)}; refused")
        if out is not None and len(times) < declared:
            out[len(times)] = frame
        else:
            extra.append(frame)
        times.append(t)
    if not times:
        raise VideoError(path, "decoded no frames (truncated or corrupt file)")
    if declared and len(times) < declared:
        raise VideoError(path, f"truncated: decoded {len(times)} of the {declared} frames its container declares")
    frames = out[: len(times)] if out is not None and not extra else np.concatenate(
        ([out] if out is not None else []) + [np.stack(extra)])
    return frames, np.asarray(times, dtype=np.float64)


def _pick_lossless_codec() -> tuple[str, str, dict[str, str]]:
    for codec, pix_fmt, options in (
        ("libx264rgb", "rgb24", {"qp": "0", "preset": "veryfast"}),
        ("libx264", "yuv444p", {"qp": "0", "preset": "veryfast"}),
        ("ffv1", "bgr0", {}),
    ):
        try:
            av.codec.Codec(codec, "w")
        except (av.error.FFmpegError, ValueError):
            continue
        return codec, pix_fmt, options
    raise RuntimeError("PyAV has none of libx264rgb, libx264, ffv1 encoders")


def write_video(path: str | Path, frames: np.ndarray, fps: int, lossless: bool = True, crf: int = 18) -> Path:
    """Write (T, H, W, 3) uint8 RGB frames to ``path`` atomically (temporary name, then rename); ``crf``: the
    libx264 quality of a lossy (yuv420p) file."""
    path = Path(path)
    frames = np.asarray(frames)
    if frames.ndim != 4 or frames.shape[-1] != 3 or frames.dtype != np.uint8:
        raise ValueError(f"write_video({path}): frames must be (T, H, W, 3) uint8, got {frames.shape} {frames.dtype}")
    if lossless:
        codec, pix_fmt, options = _pick_lossless_codec()
    else:
        codec, pix_fmt, options = "libx264", "yuv420p", {"crf": str(int(crf)), "preset": "veryfast"}
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    quiet_ffmpeg()
    try:
        with av.open(str(tmp), mode="w", format="mp4") as container:
            stream = container.add_stream(codec, rate=Fraction(fps))
            stream.width, stream.height = frames.shape[2], frames.shape[1]
            stream.pix_fmt = pix_fmt
            stream.options = options
            for frame in frames:
                container.mux(stream.encode(av.VideoFrame.from_ndarray(frame, format="rgb24")))
            container.mux(stream.encode())
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


def frames_key(frames: np.ndarray) -> str:
    """sha256 of decoded frames and their shape: the same video, however it reached a scorer, has one key (the
    caches of generated-clip features and of rollouts)."""
    import hashlib

    digest = hashlib.sha256(np.ascontiguousarray(frames, dtype=np.uint8).tobytes())
    digest.update(str(np.asarray(frames).shape).encode())
    return digest.hexdigest()
