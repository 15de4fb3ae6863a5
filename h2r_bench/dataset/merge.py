"""Merge the per-rank splits of a sharded writer (``ROOT.shard-<r>-of-<w>``) into one split at ROOT.

``h2r-bench synth`` under ``torchrun`` gives rank r the sources r, r+w, r+2w, ... and writes them to
``ROOT.shard-<r>-of-<w>``. :func:`merge_shards` checks that the w shards belong together (every rank
0..w-1 present, one world size, each a complete h2r-bench split whose info.json records that rank
and world size, with the round-robin share of clips, one source / protocol / feature set, no clip id
twice) and only then writes ROOT:

* the LeRobot dataset through lerobot's own ``aggregate_datasets`` (shards in rank order; video
  files are copied or concatenated packet by packet, never re-encoded, so frames stay identical).
  Shards with a feature of 2+ dimensions (``observation.hand_keypoints``), which lerobot 0.6.1's
  aggregate cannot merge (see :func:`aggregatable`), are re-written through h2r-bench's writer
  instead (videos re-encoded; recorded in ``info.json``). ``synth`` shards hold only videos.
* the sidecar: ``clips.jsonl`` in the sources' order (rank r's clip j is source ``j*w + r``, the order
  a single-process run writes), each row pointing at its episode in the merged dataset; the
  manifest rebuilt over the merged video files; every clip's extras; ``info.json`` with the shards'
  ``extra`` plus ``merged_from``.

Everything is written under ``.ROOT.tmp-<pid>`` and renamed into place when complete, so a failure
leaves nothing at ROOT. The shards stay as they are unless ``remove_shards``.
"""

from __future__ import annotations

import os
import re
import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from h2r_bench.dataset import layout
from h2r_bench.errors import DatasetError
from h2r_bench.logs import writers_kept_quiet

_SHARD = re.compile(r"^(?P<name>.+)\.shard-(?P<rank>\d+)-of-(?P<world>\d+)$")


@dataclass
class Shard:
    rank: int
    world: int
    root: Path
    info: layout.SplitInfo
    rows: list[dict[str, Any]]


@dataclass
class MergeReport:
    root: Path
    world_size: int
    clips: int
    shards: list[Path] = field(default_factory=list)
    removed: bool = False


def shard_name(root: Path, rank: int, world: int) -> Path:
    """Where rank ``rank`` of ``world`` writes its part of ``root``."""
    return root.with_name(f"{root.name}.shard-{rank}-of-{world}")


def find_shards(root: str | Path) -> list[Shard]:
    """The shards of ``root``, checked to form one complete set; :class:`DatasetError` says what is wrong."""
    root = Path(root)
    found: dict[int, list[tuple[int, Path]]] = {}
    for path in sorted(root.parent.glob(f"{root.name}.shard-*-of-*")):
        match = _SHARD.match(path.name)
        if match and match["name"] == root.name and path.is_dir():
            found.setdefault(int(match["world"]), []).append((int(match["rank"]), path))
    if not found:
        raise DatasetError(f"{root}: no shards {root.name}.shard-<r>-of-<w> in {root.parent} "
                           "(write them with `torchrun ... -m h2r_bench.cli synth --out ROOT`)")
    if len(found) > 1:
        raise DatasetError(f"{root}: shards of several world sizes ({', '.join(map(str, sorted(found)))}) are present; "
                           "keep only one run's shards")
    world, ranks = next(iter(found.items()))
    missing = sorted(set(range(world)) - {r for r, _ in ranks})
    extra = sorted(r for r, _ in ranks if r >= world)
    if missing or extra:
        raise DatasetError(f"{root}: shard(s) of rank {', '.join(map(str, missing or extra))} "
                           f"{'missing' if missing else 'out of range'} for a world of {world} "
                           f"(found {', '.join(p.name for _, p in sorted(ranks))})")
    shards = []
    for rank, path in sorted(ranks):
        if not layout.is_split_root(path):
            raise DatasetError(f"{path}: not a complete split (no {layout.INFO_PATH}); did rank {rank} finish?")
        info, rows = layout.load_info(path), layout.load_clips(path)
        if info.num_clips != len(rows):
            raise DatasetError(f"{path}: info.json counts {info.num_clips} clips, clips.jsonl holds {len(rows)}")
        if "rank" not in info.extra or "world_size" not in info.extra:  # a name alone is no proof of a shard
            raise DatasetError(f"{path}: its info.json records no rank / world_size, so it was not written as rank "
                               f"{rank} of {world} of a sharded run (`torchrun ... synth`); a folder named like a "
                               "shard is not merged")
        recorded = (info.extra["rank"], info.extra["world_size"])
        if recorded != (rank, world):
            raise DatasetError(f"{path}: its info.json says rank {recorded[0]} of {recorded[1]}, its name rank {rank} of {world}")
        shards.append(Shard(rank, world, path, info, rows))
    _check_compatible(root, shards)
    return shards


def _check_compatible(root: Path, shards: list[Shard]) -> None:
    first = shards[0]
    for shard in shards[1:]:
        for what in ("source", "protocol", "features", "layout_version"):
            if getattr(shard.info, what) != getattr(first.info, what):
                raise DatasetError(f"{shard.root}: {what} {getattr(shard.info, what)!r} differs from "
                                   f"{first.root.name}'s {getattr(first.info, what)!r}")
    counts = [len(s.rows) for s in shards]
    if max(counts) - min(counts) > 1 or counts != sorted(counts, reverse=True):
        raise DatasetError(f"{root}: shard sizes {counts} are not a round-robin share of one source list "
                           "(rank r takes sources r, r+w, ...); a shard is incomplete or from another run")
    owner: dict[str, Path] = {}
    for shard in shards:
        for row in shard.rows:
            if row["clip_id"] in owner:
                raise DatasetError(f"{root}: clip id {row['clip_id']} is in both {owner[row['clip_id']].name} "
                                   f"and {shard.root.name}")
            owner[row["clip_id"]] = shard.root


def source_order(shards: list[Shard]) -> list[tuple[Shard, int]]:
    """(shard, row) pairs in the sources' order: rank r's clip j is source ``j * w + r``."""
    return [(shard, j) for j in range(len(shards[0].rows)) for shard in shards if j < len(shard.rows)]


def aggregatable(features: list[str], lerobot_features: dict[str, dict[str, Any]]) -> bool:
    """lerobot 0.6.1's ``aggregate_datasets`` re-reads the data parquet through pandas, which fails on
    features of two or more dimensions (``observation.hand_keypoints`` (2, 21, 3)); those shards are
    re-written through h2r-bench's writer instead."""
    return all(spec["dtype"] == "video" or len(spec.get("shape") or ()) <= 1 for spec in lerobot_features.values())


def merge_shards(root: str | Path, *, name: str | None = None, overwrite: bool = False,
                 remove_shards: bool = False, progress: bool = True) -> MergeReport:
    """Check the shards of ``root`` and write them as one split at ``root`` (see the module docstring)."""
    import json

    from h2r_bench.atomic import clean_stale
    from h2r_bench.dataset.writer import check_out

    root = Path(root)
    check_out(root, overwrite=overwrite)
    shards = find_shards(root)
    first = shards[0].info
    repo_id = first.repo_id.rsplit(".shard-", 1)[0]
    split = name or root.name
    extra = {k: v for k, v in first.extra.items() if k not in ("rank", "world_size")}
    extra["merged_from"] = {"world_size": len(shards), "shards": [s.root.name for s in shards],
                            "order": "sources' order (rank r held sources r, r+w, ...)"}
    lerobot_features = json.loads((shards[0].root / layout.LEROBOT_INFO_PATH).read_text())["features"]
    clean_stale(root.parent)
    if aggregatable(first.features, lerobot_features):
        extra["merged_from"]["by"] = "lerobot aggregate_datasets (video files copied, not re-encoded)"
        rows = _aggregate(root, shards, repo_id, split, extra)
    else:
        extra["merged_from"]["by"] = ("h2r-bench writer (videos re-encoded: lerobot 0.6.1's aggregate_datasets "
                                      "cannot merge features of 2+ dimensions)")
        rows = _rewrite(root, shards, repo_id, split, extra, overwrite, progress)
    report = MergeReport(root, len(shards), rows, [s.root for s in shards])
    if remove_shards:
        for shard in shards:
            shutil.rmtree(shard.root)
        report.removed = True
    return report


@writers_kept_quiet()  # SVT-AV1's banner and HF datasets' bars off while lerobot writes; FFmpeg kept quiet
def _aggregate(root: Path, shards: list[Shard], repo_id: str, split: str, extra: dict[str, Any]) -> int:
    from lerobot.datasets.aggregate import aggregate_datasets

    from h2r_bench.dataset.writer import _check_frame_counts, _video_locations
    from h2r_bench.dataset.outputs import swap_into_place
    from h2r_bench.protocol import ClipSpec

    first = shards[0].info
    tmp = root.with_name(f".{root.name}.tmp-{os.getpid()}")
    shutil.rmtree(tmp, ignore_errors=True)
    try:
        aggregate_datasets([s.info.repo_id for s in shards], repo_id, roots=[s.root for s in shards], aggr_root=tmp)
        offsets = [sum(len(s.rows) for s in shards[:r]) for r in range(len(shards))]
        total = offsets[-1] + len(shards[-1].rows)
        keys = tuple(k for k in layout.VIDEO_KEYS if k in first.features)
        videos = _video_locations(tmp, repo_id, keys)
        if len(videos) != total:
            raise DatasetError(f"{root}: lerobot's aggregate wrote {len(videos)} episodes, the shards hold {total}")
        rows = []
        for shard, j in source_order(shards):
            row = dict(shard.rows[j])
            row["episode_index"] = offsets[shard.rank] + j
            row["videos"] = videos[row["episode_index"]]
            rows.append(row)
            src = layout.extras_path(shard.root, row["clip_id"])
            if src.is_file():
                dst = layout.extras_path(tmp, row["clip_id"])
                dst.parent.mkdir(parents=True, exist_ok=True)
                shutil.copyfile(src, dst)
        _check_frame_counts(tmp, rows, ClipSpec(**first.protocol))
        layout.write_clips(rows, tmp)
        layout.write_manifest(layout.build_manifest(tmp, split, rows), tmp)
        layout.write_info(layout.SplitInfo(split=split, repo_id=repo_id, source=first.source, num_clips=len(rows),
                                           protocol=first.protocol, features=first.features, extra=extra), tmp)
        swap_into_place(tmp, root)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return len(rows)


def _rewrite(root: Path, shards: list[Shard], repo_id: str, split: str, extra: dict[str, Any], overwrite: bool,
             progress: bool) -> int:
    from h2r_bench.dataset.loader import PairedClipDataset
    from h2r_bench.dataset.writer import write_paired_dataset
    from h2r_bench.protocol import ClipSpec

    readers = {s.rank: PairedClipDataset(s.root, with_labels=True) for s in shards}
    order = source_order(shards)
    clips = (readers[shard.rank].clip(shard.rows[j]["clip_id"]) for shard, j in order)
    write_paired_dataset(root, clips, repo_id, split=split, source=shards[0].info.source,
                         spec=ClipSpec(**shards[0].info.protocol), progress=progress, expected=len(order),
                         overwrite=overwrite, extra_info=extra)
    return len(order)
