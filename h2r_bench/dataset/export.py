"""A split's model inputs as plain files, for generating predictions on another machine (``data clips --export``).

Layout of an export::

    DIR/
    ├── inputs.json              split, manifest hash, protocol, and per clip: id, task, the two files below
    ├── human/<clip_id>.mp4      the human video (lossless H.264 RGB, 41 frames at 8 FPS, 416 x 224)
    └── first_frame/<clip_id>.png  the first robot frame (the extra input of mode hi2r)

A model turns each human video (+ task text, + first frame in hi2r) into ``<clip_id>.mp4`` of the same shape;
``h2r-bench eval --pred`` scores the folder of those files. Nothing else of the split (the reference robot
video, labels) is written.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from h2r_bench.dataset.outputs import Kind, check_out, staged

INPUTS_FILE = "inputs.json"
FORMAT = "h2r-bench.inputs"


def _listing(path: Path) -> dict:
    """The export's inputs.json (bounded: the folder is the user's), or {} when it cannot be read."""
    from h2r_bench import safejson

    try:
        listing = safejson.load_path(path / INPUTS_FILE)
    except (OSError, ValueError):  # safejson.JSONProblems is a ValueError
        return {}
    return listing if isinstance(listing, dict) else {}


def _is_export(path: Path) -> bool:
    return _listing(path).get("format") == FORMAT


def _written(path: Path) -> set[str]:
    """The files an export wrote: inputs.json and the files it lists (an unreadable listing lists nothing)."""
    clips = _listing(path).get("clips") or []
    files = {INPUTS_FILE}
    for clip in clips if isinstance(clips, list) else []:
        clip_id = clip.get("clip_id") if isinstance(clip, dict) else None
        if isinstance(clip_id, str) and "/" not in clip_id and clip_id not in (".", ".."):
            files |= {f"human/{clip_id}.mp4", f"first_frame/{clip_id}.png"} & {clip.get("human"), clip.get("first_frame")}
    return files


EXPORT = Kind("a clips export", _is_export, f"no {INPUTS_FILE} of `h2r-bench data clips --export`", written=_written)


def clip_rows(split) -> list[dict[str, Any]]:
    """Per clip of ``split`` (a ``LocalSplit``), in manifest order: ``clip_id`` and ``task``."""
    from h2r_bench.dataset import layout

    tasks = {row["clip_id"]: row["task"] for row in layout.load_clips(split.root)}
    return [{"clip_id": clip_id, "task": tasks[clip_id]} for clip_id in split.clip_ids]


def export_inputs(split, out: str | Path, *, overwrite: bool = False, progress: bool = True) -> Path:
    """Write ``out`` (see the module docstring) from ``split``; an existing folder only with ``overwrite``."""
    from PIL import Image
    from tqdm import tqdm

    from h2r_bench.atomic import write_json_atomic
    from h2r_bench.dataset.loader import PairedClipDataset
    from h2r_bench.protocol import PROTOCOL
    from h2r_bench.video import write_video

    out = check_out(out, overwrite=overwrite, inputs=[split.root], kind=EXPORT, name="--export")
    dataset = PairedClipDataset(split.root)
    rows = clip_rows(split)
    with staged(out) as tmp:
        (tmp / "human").mkdir()
        (tmp / "first_frame").mkdir()
        for row in tqdm(rows, desc=f"exporting {split.name}", unit="clip", disable=not progress):
            clip = dataset.clip(row["clip_id"])
            write_video(tmp / "human" / f"{clip.clip_id}.mp4", clip.human, fps=PROTOCOL.fps)
            first = clip.extras.get("first_frame", clip.robot[0] if clip.robot is not None else None)
            if first is not None:
                Image.fromarray(first).save(tmp / "first_frame" / f"{clip.clip_id}.png")
                row["first_frame"] = f"first_frame/{clip.clip_id}.png"
            row["human"] = f"human/{clip.clip_id}.mp4"
        write_json_atomic(tmp / INPUTS_FILE, {"format": FORMAT, "split": split.name, "manifest_hash": split.manifest_hash,
                                              "protocol": PROTOCOL.to_dict(), "clips": rows})
    dataset.close()
    return Path(out)
