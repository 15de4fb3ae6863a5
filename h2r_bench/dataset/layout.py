"""On-disk layout of an h2r-bench paired split: a LeRobot v3.0 dataset plus a sidecar folder.

```
ROOT/
├── meta/ data/ videos/        LeRobot v3.0 (one episode = one paired clip), written by lerobot
└── h2r_bench/
    ├── info.json              layout version, protocol, split name, source, feature names
    ├── clips.jsonl            one row per clip: clip_id, episode_index, task, metadata
    ├── manifest.json          clip ids + sha256 of every video file; its hash names the split version
    └── extras/<clip_id>.npz   per-clip arrays (masks, 2-D keypoints, object poses), no pickles
```

Everything in the sidecar is JSON or ``.npz`` (loaded with ``allow_pickle=False``), readable
without h2r-bench. IO helpers come in pairs that take the dataset root.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Iterable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from h2r_bench.atomic import write_json_atomic, write_text_atomic
from h2r_bench.errors import DatasetError

LAYOUT_VERSION = 1
SIDECAR_DIR = "h2r_bench"
INFO_PATH = f"{SIDECAR_DIR}/info.json"
CLIPS_PATH = f"{SIDECAR_DIR}/clips.jsonl"
MANIFEST_PATH = f"{SIDECAR_DIR}/manifest.json"
EXTRAS_DIR = f"{SIDECAR_DIR}/extras"
LEROBOT_INFO_PATH = "meta/info.json"

HUMAN_KEY = "observation.images.human"
ROBOT_KEY = "observation.images.robot"
STATE_KEY = "observation.state"
ACTION_KEY = "action"
KEYPOINTS_KEY = "observation.hand_keypoints"
CLIP_ID_KEY = "clip_id"
VIDEO_KEYS = (HUMAN_KEY, ROBOT_KEY)


@dataclass
class SplitInfo:
    """Contents of ``h2r_bench/info.json``."""

    split: str
    repo_id: str
    source: str
    num_clips: int
    protocol: dict[str, int]
    features: list[str]
    layout_version: int = LAYOUT_VERSION
    extra: dict[str, Any] = field(default_factory=dict)


def is_split_root(path: str | Path) -> bool:
    """Is ``path`` the root of a split written by h2r-bench (it holds ``h2r_bench/info.json``)?"""
    return (Path(path) / INFO_PATH).is_file()


def _read_json(path: Path) -> Any:
    if not path.is_file():
        raise DatasetError(f"{path}: missing; is {path.parents[1]} a dataset written by h2r-bench?")
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as err:
        raise DatasetError(f"{path}: not valid JSON ({err})") from err


def write_info(info: SplitInfo, root: Path) -> None:
    write_json_atomic(Path(root) / INFO_PATH, asdict(info))


def load_info(root: Path) -> SplitInfo:
    raw = _read_json(Path(root) / INFO_PATH)
    if raw.get("layout_version") != LAYOUT_VERSION:
        raise DatasetError(
            f"{Path(root) / INFO_PATH}: layout version {raw.get('layout_version')!r}, this h2r-bench reads {LAYOUT_VERSION}"
        )
    return SplitInfo(**raw)


def write_clips(rows: Iterable[dict[str, Any]], root: Path) -> None:
    write_text_atomic(Path(root) / CLIPS_PATH, "".join(json.dumps(row, allow_nan=False) + "\n" for row in rows))


def load_clips(root: Path) -> list[dict[str, Any]]:
    path = Path(root) / CLIPS_PATH
    if not path.is_file():
        raise DatasetError(f"{path}: missing; is {root} a dataset written by h2r-bench?")
    rows = []
    for n, line in enumerate(path.read_text().splitlines(), 1):
        try:
            rows.append(json.loads(line))
        except json.JSONDecodeError as err:
            raise DatasetError(f"{path}:{n}: not valid JSON ({err})") from err
    return rows


def extras_path(root: Path, clip_id: str) -> Path:
    return Path(root) / EXTRAS_DIR / f"{clip_id}.npz"


def write_extras(arrays: dict[str, np.ndarray], root: Path, clip_id: str) -> None:
    path = extras_path(root, clip_id)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.tmp-{os.getpid()}.npz")
    np.savez_compressed(tmp, **{k: np.asarray(v) for k, v in arrays.items()})
    os.replace(tmp, path)


def load_extras(root: Path, clip_id: str, keys: Iterable[str] | None = None) -> dict[str, np.ndarray]:
    """Per-clip arrays of one clip (all, or only ``keys`` that exist; {} when none); never unpickles."""
    path = extras_path(root, clip_id)
    if not path.is_file():
        return {}
    with np.load(path, allow_pickle=False) as npz:
        wanted = npz.files if keys is None else [k for k in keys if k in npz.files]
        return {k: npz[k] for k in wanted}


def sha256_file(path: Path, chunk: int = 1 << 20) -> str:
    digest = hashlib.sha256()
    with Path(path).open("rb") as f:
        while block := f.read(chunk):
            digest.update(block)
    return digest.hexdigest()


def manifest_hash(manifest: dict[str, Any]) -> str:
    """``sha256:<hex>`` of the canonical JSON of the manifest's split, clips and files."""
    body = {k: manifest[k] for k in ("split", "clips", "files")}
    canonical = json.dumps(body, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return "sha256:" + hashlib.sha256(canonical.encode()).hexdigest()


def build_manifest(root: Path, split: str, clip_rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Manifest of a written dataset: clip ids, the video file each clip lives in, sha256 of every file."""
    root = Path(root)
    files = {str(p.relative_to(root)): sha256_file(p) for p in sorted((root / "videos").rglob("*.mp4"))}
    clips = [{"clip_id": r["clip_id"], "episode_index": r["episode_index"], "videos": r["videos"]} for r in clip_rows]
    manifest = {"format": "h2r-bench.manifest", "format_version": 1, "split": split, "clips": clips, "files": files}
    manifest["manifest_hash"] = manifest_hash(manifest)
    return manifest


def write_manifest(manifest: dict[str, Any], root: Path) -> None:
    write_json_atomic(Path(root) / MANIFEST_PATH, manifest)


def load_manifest(root: Path) -> dict[str, Any]:
    path = Path(root) / MANIFEST_PATH
    manifest = _read_json(path)
    recorded, actual = manifest.get("manifest_hash"), manifest_hash(manifest)
    if recorded != actual:
        raise DatasetError(f"{path}: recorded hash {recorded} does not match its contents ({actual}); the file was edited")
    return manifest


def verify_files(root: Path, manifest: dict[str, Any]) -> list[str]:
    """Problems found comparing the video files on disk with the manifest's sha256 ([] when all match)."""
    problems = []
    for rel, expected in manifest["files"].items():
        path = Path(root) / rel
        if not path.is_file():
            problems.append(f"{path}: missing")
        elif sha256_file(path) != expected:
            problems.append(f"{path}: sha256 differs from the manifest")
    return problems
