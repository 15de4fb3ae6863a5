"""Store `PairedClip`s as an h2r-bench split: LeRobot's own writer plus the sidecar of `layout`.

The dataset is built under a temporary name beside ``root`` and renamed into place only when
every clip is written and every coded frame checked against the frame given (``coded``), so a
failure half-way (a corrupt source, Ctrl-C) never leaves a partial split and never touches one that
is already there. ``overwrite`` replaces only a folder that is
an h2r-bench split and holds none of the inputs; temporary folders of killed writers are removed.
"""

from __future__ import annotations

import contextlib
import itertools
import os
import shutil
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from h2r_bench.atomic import clean_stale
from h2r_bench.dataset import layout
from h2r_bench.dataset.coded import CodedFrameCheck, rgb_encoder
from h2r_bench.dataset.record import PairedClip
from h2r_bench.errors import DatasetError
from h2r_bench.logs import writers_kept_quiet
from h2r_bench.dataset.outputs import check_out, swap_into_place  # noqa: F401  (check_out: this module's API too)
from h2r_bench.protocol import PROTOCOL, ClipSpec


def paired_features(first: PairedClip, spec: ClipSpec = PROTOCOL) -> dict[str, dict[str, Any]]:
    """LeRobot feature spec of a split, taken from its first clip (every clip must match it)."""
    video = {"dtype": "video", "shape": spec.frame_shape, "names": ["height", "width", "channels"]}
    features: dict[str, dict[str, Any]] = {layout.HUMAN_KEY: dict(video)}
    if first.robot is not None:  # else a human-only split
        features[layout.ROBOT_KEY] = dict(video)
    if first.state is not None:
        names = first.meta.get("state_names") or [f"state_{i}" for i in range(first.state.shape[1])]
        features[layout.STATE_KEY] = {"dtype": "float32", "shape": (first.state.shape[1],), "names": list(names)}
    if first.action is not None:
        names = first.meta.get("action_names") or [f"action_{i}" for i in range(first.action.shape[1])]
        features[layout.ACTION_KEY] = {"dtype": "float32", "shape": (first.action.shape[1],), "names": list(names)}
    if first.hand_keypoints is not None:
        features[layout.KEYPOINTS_KEY] = {"dtype": "float32", "shape": (2, 21, 3), "names": ["hand", "keypoint", "xyz"]}
    features[layout.CLIP_ID_KEY] = {"dtype": "string", "shape": (1,), "names": None}
    return features


def _check_matches(clip: PairedClip, features: dict[str, dict[str, Any]]) -> None:
    if (layout.ROBOT_KEY in features) != (clip.robot is not None):
        raise ValueError(f"clip {clip.clip_id}: robot video is {'missing' if clip.robot is None else 'present'}, unlike the first clip")
    for key, attr in ((layout.STATE_KEY, "state"), (layout.ACTION_KEY, "action"), (layout.KEYPOINTS_KEY, "hand_keypoints")):
        array = getattr(clip, attr)
        if (key in features) != (array is not None):
            raise ValueError(f"clip {clip.clip_id}: {attr} is {'missing' if array is None else 'present'}, unlike the first clip")
        if array is not None and tuple(array.shape[1:]) != tuple(features[key]["shape"]):
            raise ValueError(f"clip {clip.clip_id}: {attr} has shape {array.shape[1:]} per frame, the split has {features[key]['shape']}")


def _frames(clip: PairedClip, features: dict[str, dict[str, Any]]) -> Iterator[dict[str, Any]]:
    for t in range(len(clip.human)):
        frame: dict[str, Any] = {
            layout.HUMAN_KEY: clip.human[t],
            layout.CLIP_ID_KEY: clip.clip_id,
            "task": clip.task,
        }
        if layout.ROBOT_KEY in features:
            frame[layout.ROBOT_KEY] = clip.robot[t]
        if layout.STATE_KEY in features:
            frame[layout.STATE_KEY] = np.asarray(clip.state[t], dtype=np.float32)
        if layout.ACTION_KEY in features:
            frame[layout.ACTION_KEY] = np.asarray(clip.action[t], dtype=np.float32)
        if layout.KEYPOINTS_KEY in features:
            frame[layout.KEYPOINTS_KEY] = np.asarray(clip.hand_keypoints[t], dtype=np.float32)
        yield frame


def _video_locations(tmp_root: Path, repo_id: str, keys: tuple[str, ...] = layout.VIDEO_KEYS) -> list[dict[str, dict[str, Any]]]:
    """Per episode: the video file (relative path) and time range of each camera."""
    from lerobot.datasets.dataset_metadata import LeRobotDatasetMetadata

    meta = LeRobotDatasetMetadata(repo_id, root=tmp_root)
    locations = []
    for ep in range(meta.total_episodes):
        row = meta.episodes[ep]
        locations.append(
            {
                key: {
                    "file": str(meta.get_video_file_path(ep, key)),
                    "from_timestamp": float(row[f"videos/{key}/from_timestamp"]),
                    "to_timestamp": float(row[f"videos/{key}/to_timestamp"]),
                }
                for key in keys
            }
        )
    return locations


@writers_kept_quiet()  # SVT-AV1's banner and HF datasets' bars off while lerobot writes; FFmpeg kept quiet
def write_paired_dataset(
    root: str | Path,
    clips: Iterable[PairedClip],
    repo_id: str,
    *,
    split: str | None = None,
    source: str = "unknown",
    spec: ClipSpec = PROTOCOL,
    progress: bool = True,
    expected: int | None = None,
    overwrite: bool = False,
    extra_info: dict[str, Any] | None = None,
    inputs: Iterable[str | Path] = (),
) -> Path:
    """Write ``clips`` as one LeRobot dataset at ``root`` (one episode per clip) and return ``root``.

    ``repo_id`` is the LeRobot repo id recorded in the metadata; ``split`` names the split in the
    manifest (defaults to ``repo_id``). ``expected`` sizes the progress bar. ``inputs`` are the
    source folders/files: ``root`` may not be or contain one of them.
    """
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    root = Path(root)
    check_out(root, overwrite=overwrite, inputs=inputs)
    clean_stale(root.parent)
    clips = iter(clips)
    try:
        first = next(clips)
    except StopIteration:
        raise DatasetError(f"{root}: no clips to write (every source was filtered out or the input is empty)") from None
    first.validate(spec)
    features = paired_features(first, spec)

    tmp_root = root.with_name(f".{root.name}.tmp-{os.getpid()}")
    shutil.rmtree(tmp_root, ignore_errors=True)
    tmp_root.parent.mkdir(parents=True, exist_ok=True)
    rows: list[dict[str, Any]] = []
    seen: set[str] = set()
    dataset = None
    keys = tuple(k for k in layout.VIDEO_KEYS if k in features)
    coded = CodedFrameCheck(tmp_root.parent, root.name, keys, spec.num_frames)
    try:
        dataset = LeRobotDataset.create(
            repo_id, fps=spec.fps, features=features, root=tmp_root, use_videos=True, streaming_encoding=True,
            video_backend="pyav", rgb_encoder=rgb_encoder(),  # settings that code every frame right (coded.py)
            # lerobot's streaming encoder drops frames when its queue is full; one episode must fit.
            encoder_queue_maxsize=spec.num_frames + 8,
        )
        bar = tqdm(total=expected, desc=f"writing {split or repo_id}", unit="clip", disable=not progress)
        for index, clip in enumerate(itertools.chain([first], clips)):
            clip.validate(spec)
            _check_matches(clip, features)
            if clip.clip_id in seen:
                raise ValueError(f"clip id {clip.clip_id} appears twice")
            seen.add(clip.clip_id)
            for frame in _frames(clip, features):
                for key in keys:
                    coded.add(key, frame[key])
                dataset.add_frame(frame)
            dataset.save_episode()
            if clip.extras:
                layout.write_extras(clip.extras, tmp_root, clip.clip_id)
            rows.append({"clip_id": clip.clip_id, "episode_index": index, "task": clip.task, "meta": clip.meta})
            bar.update(1)
        bar.close()
        dataset.finalize()
        for row, videos in zip(rows, _video_locations(tmp_root, repo_id, keys), strict=True):
            row["videos"] = videos
        _check_frame_counts(tmp_root, rows, spec)
        coded.check(tmp_root, rows)
        layout.write_clips(rows, tmp_root)
        manifest = layout.build_manifest(tmp_root, split or repo_id, rows)
        layout.write_manifest(manifest, tmp_root)
        info = layout.SplitInfo(
            split=split or repo_id,
            repo_id=repo_id,
            source=source,
            num_clips=len(rows),
            protocol=spec.to_dict(),
            features=list(features),
            extra=extra_info or {},
        )
        layout.write_info(info, tmp_root)
        swap_into_place(tmp_root, root)
    except BaseException:
        if dataset is not None:  # stop lerobot's encoder threads before the folder goes
            with contextlib.suppress(Exception):
                dataset.writer.cancel_pending_videos()
                dataset.finalize()
        raise
    finally:
        coded.close()
        shutil.rmtree(tmp_root, ignore_errors=True)
    return root


def _check_frame_counts(tmp_root: Path, rows: list[dict[str, Any]], spec: ClipSpec) -> None:
    """Every video file holds exactly its episodes' frames (an encoder that dropped one is caught here)."""
    from h2r_bench.video import probe_video

    expected: dict[str, int] = {}
    for row in rows:
        for where in row["videos"].values():
            expected[where["file"]] = expected.get(where["file"], 0) + spec.num_frames
    for rel, frames in expected.items():
        found = probe_video(tmp_root / rel).num_frames
        if found != frames:
            raise DatasetError(f"{rel}: the encoder wrote {found} frames, the episodes in it hold {frames}")
