"""Read an h2r-bench split back as `PairedClip`s or batched `ClipBatch`es.

Episode boundaries come from LeRobot's own metadata (``LeRobotDatasetMetadata``); each clip's
frame range is then decoded in one sequential PyAV pass per camera. ``LeRobotDataset.__getitem__``
seeks and decodes every frame on its own, about 30x slower on these machines (see
``benchmarks/bench_loader.py``).
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
import torch

from h2r_bench.dataset import layout
from h2r_bench.dataset.record import PairedClip
from h2r_bench.errors import DatasetError, VideoError
from h2r_bench.protocol import PROTOCOL, ClipSpec
from h2r_bench.video import RangeReader


@dataclass
class ClipBatch:
    """A batch of paired clips as tensors; videos are (B, T, H, W, 3), uint8 or float in [0, 1]."""

    human: torch.Tensor
    robot: torch.Tensor
    first_robot_frame: torch.Tensor
    task: list[str]
    clip_ids: list[str]
    meta: list[dict[str, Any]]
    state: torch.Tensor | None = None
    action: torch.Tensor | None = None
    labels: list[dict[str, Any]] | None = None  # with_labels: per clip, the extras + state/action/keypoints
    calibration: list[Any] | None = None  # per clip, a `h2r_bench.calibration.Calibration` or None (unknown)

    def __len__(self) -> int:
        return len(self.clip_ids)


def collate(clips: Sequence[PairedClip], dtype: torch.dtype = torch.uint8, with_labels: bool = False) -> ClipBatch:
    """Stack clips into a `ClipBatch`; a float ``dtype`` scales videos to [0, 1]."""

    def video(arrays: list[np.ndarray]) -> torch.Tensor:
        stacked = torch.from_numpy(arrays[0][None] if len(arrays) == 1 else np.stack(arrays))  # B=1: no copy
        return stacked if dtype == torch.uint8 else stacked.to(dtype) / 255.0

    def optional(name: str) -> torch.Tensor | None:
        arrays = [getattr(c, name) for c in clips]
        return None if any(a is None for a in arrays) else torch.from_numpy(np.stack(arrays))

    from h2r_bench.calibration import clip_calibration

    human_only = any(c.robot is None for c in clips)  # a human-only split (no robot video yet: `h2r-bench synth`)
    first = [c.extras.get("first_frame", c.robot[0] if c.robot is not None else None) for c in clips]
    return ClipBatch(
        human=video([c.human for c in clips]),
        robot=None if human_only else video([c.robot for c in clips]),
        first_robot_frame=None if any(f is None for f in first) else video(first),
        task=[c.task for c in clips],
        clip_ids=[c.clip_id for c in clips],
        meta=[c.meta for c in clips],
        state=optional("state"),
        action=optional("action"),
        labels=[_labels_of(c) for c in clips] if with_labels else None,
        calibration=[clip_calibration(c.meta, c.extras) for c in clips],
    )


def _labels_of(clip: PairedClip) -> dict[str, Any]:
    labels: dict[str, Any] = dict(clip.extras)
    for name in ("state", "action", "hand_keypoints"):
        if getattr(clip, name) is not None:
            labels[name] = getattr(clip, name)
    return labels


# Split names belong to the split registry, a layer above this one: it is named by a string entry point, as the
# model registry names its adapters (docs/architecture.md, "Entry points").
SPLIT_NAMES_ENTRY = "h2r_bench.splits:resolve_split"


def split_root(split: str | Path) -> Path:
    """The dataset root of ``split``: a split root as it is, or a split name (``sim-h2r/tiny``) as every command takes it."""
    path = Path(split).expanduser()
    if (path / layout.LEROBOT_INFO_PATH).is_file():
        return path
    import importlib

    module, name = SPLIT_NAMES_ENTRY.split(":")
    resolve_split = getattr(importlib.import_module(module), name)
    return resolve_split(split).root  # a registered name; else an error naming the folder or the near names


class PairedClipDataset:
    """Random access to the clips of one split (its name or root), decoding each clip in one pass per camera.

    ``with_labels`` also reads per-frame state, action, hand keypoints and the per-clip extras.
    """

    def __init__(self, root: str | Path, spec: ClipSpec = PROTOCOL, with_labels: bool = False,
                 decode_threads: int | None = None):
        self._readers: dict[Path, RangeReader] = {}  # first: close() works however far __init__ got
        self.root = split_root(root)
        self.spec = spec
        self.with_labels = with_labels
        self.decode_threads = decode_threads  # per decoder; None: FFmpeg's choice
        if not (self.root / layout.LEROBOT_INFO_PATH).is_file():
            raise DatasetError(f"{self.root}: not a LeRobot dataset (no {layout.LEROBOT_INFO_PATH})")
        self.info = layout.load_info(self.root)
        self.rows = layout.load_clips(self.root)
        self._index = {row["clip_id"]: i for i, row in enumerate(self.rows)}
        self._table_cache: tuple[Path, Any] | None = None  # one open file per camera at a time: memory stays flat

    def _reader(self, path: Path) -> RangeReader:
        if path not in self._readers:
            for other in [p for p in self._readers if p.parent == path.parent]:
                self._readers.pop(other).close()
            self._readers[path] = RangeReader(path, threads=self.decode_threads)
        return self._readers[path]

    def close(self) -> None:
        for reader in self._readers.values():
            reader.close()
        self._readers.clear()

    def __del__(self):
        if hasattr(self, "_readers"):
            self.close()

    @property
    def clip_ids(self) -> list[str]:
        return [row["clip_id"] for row in self.rows]

    def __len__(self) -> int:
        return len(self.rows)

    @cached_property
    def _meta(self):
        from lerobot.datasets.dataset_metadata import LeRobotDatasetMetadata

        return LeRobotDatasetMetadata(self.info.repo_id, root=self.root)

    def _decode(self, row: dict[str, Any], key: str) -> np.ndarray:
        where = row["videos"][key]
        path = self.root / where["file"]
        start = where["from_timestamp"]
        end = start + (self.spec.num_frames - 0.5) / self.spec.fps
        frames, count = self._reader(path).read_array(start, end, self.spec.num_frames)
        if count != self.spec.num_frames:
            expected = self.spec.num_frames
            raise VideoError(path, f"clip {row['clip_id']}: decoded {count} frames for {key}, expected {expected}")
        return frames

    def _labels(self, episode_index: int) -> dict[str, np.ndarray]:
        import pyarrow.parquet as pq

        episode = self._meta.episodes[episode_index]
        path = self.root / self._meta.get_data_file_path(episode_index)
        if self._table_cache is None or self._table_cache[0] != path:
            self._table_cache = (path, pq.read_table(path))
        table = self._table_cache[1]
        lo, hi = int(episode["dataset_from_index"]), int(episode["dataset_to_index"])
        index = table.column("index").to_numpy()
        rows = table.filter((index >= lo) & (index < hi))
        out = {}
        for key in (layout.STATE_KEY, layout.ACTION_KEY, layout.KEYPOINTS_KEY):
            if key in rows.column_names:
                out[key] = np.asarray(rows.column(key).to_pylist(), dtype=np.float32)
        return out

    def _row(self, clip_id: str) -> dict[str, Any]:
        if clip_id not in self._index:
            raise DatasetError(f"{self.root}: no clip {clip_id!r}")
        return self.rows[self._index[clip_id]]

    @property
    def human_only(self) -> bool:
        """True for a split of human videos only (``data convert epic`` output, before ``synth``)."""
        return layout.ROBOT_KEY not in self.info.features

    def video(self, clip_id: str, key: str = layout.ROBOT_KEY) -> np.ndarray:
        """One camera of one clip, (T, H, W, 3) uint8 (the evaluator needs only the robot's)."""
        row = self._row(clip_id)
        if key not in row["videos"]:
            raise DatasetError(f"{self.root}: clip {clip_id!r} has no {key} video"
                               + (" (a human-only split: add robots with `h2r-bench synth --split ...`)" if self.human_only else ""))
        return self._decode(row, key)

    def clip(self, clip_id: str) -> PairedClip:
        row = self._row(clip_id)
        clip = PairedClip(
            clip_id=clip_id,
            task=row["task"],
            human=self._decode(row, layout.HUMAN_KEY),
            robot=self._decode(row, layout.ROBOT_KEY) if layout.ROBOT_KEY in row["videos"] else None,
            meta=row.get("meta", {}),
        )
        if self.with_labels:
            labels = self._labels(row["episode_index"])
            clip.state = labels.get(layout.STATE_KEY)
            clip.action = labels.get(layout.ACTION_KEY)
            kp = labels.get(layout.KEYPOINTS_KEY)
            clip.hand_keypoints = None if kp is None else kp.reshape(len(kp), 2, 21, 3)
            clip.extras = layout.load_extras(self.root, clip_id)
        else:
            clip.extras = layout.load_extras(self.root, clip_id, keys=("first_frame", "camera_poses"))
        return clip


class PairedClipLoader:
    """Iterate over a split (its name or root, or a shard of it) in `ClipBatch`es of ``batch_size`` clips.

    ``rank`` / ``world_size`` take every ``world_size``-th clip starting at ``rank``, so that
    several processes share a split without overlap.
    """

    def __init__(
        self,
        root: str | Path,
        batch_size: int = 1,
        clip_ids: Sequence[str] | None = None,
        dtype: torch.dtype = torch.uint8,
        with_labels: bool = False,
        rank: int = 0,
        world_size: int = 1,
        spec: ClipSpec = PROTOCOL,
    ):
        if batch_size < 1:
            raise ValueError(f"batch_size must be >= 1, got {batch_size}")
        self.dataset = PairedClipDataset(root, spec=spec, with_labels=with_labels)
        ids = list(clip_ids) if clip_ids is not None else self.dataset.clip_ids
        self.clip_ids = ids[rank::world_size]
        self.batch_size = batch_size
        self.dtype = dtype
        self.with_labels = with_labels

    def __len__(self) -> int:
        return -(-len(self.clip_ids) // self.batch_size)

    def __iter__(self) -> Iterator[ClipBatch]:
        for start in range(0, len(self.clip_ids), self.batch_size):
            ids = self.clip_ids[start : start + self.batch_size]
            yield collate([self.dataset.clip(i) for i in ids], self.dtype, self.with_labels)
