"""What the video encoder wrote is what it was given: every coded frame checked against its source frame.

LeRobot's default AV1 settings (SVT-AV1 preset 12, which SVT-AV1 3.0 runs as M10; CRF 30; GOP 2) leave
blocks of a neighbouring frame where the content changed: converting EPIC-layout sources whose frames
carry their own index (50 fps, 8 kitchens, several segments per video), 5 of 2,050 written frames read
as another frame's index, though every frame given to the encoder was right. Preset 9 wrote all 2,050
right, at 1.5x the encoding time of preset 12 (preset 8: 3x). ``ENCODER`` is what the writer asks of
lerobot; :class:`CodedFrameCheck` keeps a 16x-downsampled luma thumbnail of every frame handed to the
encoder (in a temporary file, 364 bytes a frame) and, once the video files are final, decodes them and
refuses a frame whose thumbnail differs by more than ``MAX_BLOCK_DIFF`` levels (a well-coded frame:
at most about 20; a block of another frame: up to 255).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from h2r_bench.errors import DatasetError

ENCODER = {"vcodec": "libsvtav1", "pix_fmt": "yuv420p", "g": 2, "crf": 30, "preset": 9}
THUMB = (26, 14)  # (W, H): 16 x 16 pixel blocks of a 416 x 224 frame
MAX_BLOCK_DIFF = 64


def rgb_encoder():
    """The ``RGBEncoderConfig`` of ``ENCODER`` for ``LeRobotDataset.create``."""
    from lerobot.configs.video import RGBEncoderConfig

    return RGBEncoderConfig(**ENCODER)


def thumbnail(frame: np.ndarray) -> np.ndarray:
    import cv2

    gray = cv2.cvtColor(np.ascontiguousarray(frame), cv2.COLOR_RGB2GRAY)
    return cv2.resize(gray, THUMB, interpolation=cv2.INTER_AREA)


class CodedFrameCheck:
    """``add(key, frame)`` for every frame given to the encoder (clip by clip, frame by frame, key by key);
    ``check(tmp_root, rows)`` once the files are final."""

    def __init__(self, folder: Path, name: str, keys: tuple[str, ...], frames_per_clip: int):
        self.keys, self.frames = keys, frames_per_clip
        self.path = Path(folder) / f".{name}.coded.tmp-{os.getpid()}"  # swept by clean_stale if killed
        self._file = open(self.path, "wb")

    def add(self, key: str, frame: np.ndarray) -> None:
        if key in self.keys:
            self._file.write(thumbnail(frame).tobytes())

    def close(self) -> None:
        if not self._file.closed:
            self._file.close()
        self.path.unlink(missing_ok=True)

    def check(self, tmp_root: Path, rows: list[dict[str, Any]]) -> None:
        """Decode every video file; raise ``DatasetError`` naming the first clip frame the encoder got wrong."""
        from h2r_bench.video import iter_frames

        self._file.flush()
        given = np.fromfile(self.path, np.uint8).reshape(len(rows), self.frames, len(self.keys), THUMB[1], THUMB[0])
        for k, key in enumerate(self.keys):
            files: dict[str, list[int]] = {}
            for i in sorted(range(len(rows)), key=lambda i: rows[i]["videos"][key]["from_timestamp"]):
                files.setdefault(rows[i]["videos"][key]["file"], []).append(i)
            for rel, clips in files.items():
                order = [(i, t) for i in clips for t in range(self.frames)]
                for n, (_, frame) in enumerate(iter_frames(tmp_root / rel, threads=1)):
                    if n >= len(order):
                        break
                    i, t = order[n]
                    diff = int(np.abs(thumbnail(frame).astype(np.int16) - given[i, t, k]).max())
                    if diff > MAX_BLOCK_DIFF:
                        raise DatasetError(
                            f"{rel}: clip {rows[i]['clip_id']} frame {t} ({key}) was coded wrong: a 16x16 block "
                            f"differs from the frame given to the encoder by {diff} levels (a block of another "
                            f"frame; encoder settings {ENCODER}); nothing was written")
