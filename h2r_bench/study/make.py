"""``study make``: anonymised, shuffled items from several runs on one split, and the private key.

Every video is decoded and re-encoded (H.264 yuv420p, playable in browsers) under a random name, so
neither file names, nor metadata, nor byte-identical copies of a run's predictions tell a method.
Items are shuffled once here (seeded) and again per rater in the page.
"""

from __future__ import annotations

import json
import os
import random
import secrets
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tqdm import tqdm

from h2r_bench.atomic import write_json_atomic, write_text_atomic
from h2r_bench.errors import H2RError
from h2r_bench.study.layout import (KEY_FILE, KEY_FORMAT, KINDS, MEDIA_DIR, PAGE_DIR, STUDY_FILE, STUDY_FORMAT)


@dataclass(frozen=True)
class RunRef:
    label: str
    folder: Path
    model: str
    mode: str
    split: str
    manifest_hash: str


def parse_run(spec: str) -> RunRef:
    """``RUN`` or ``LABEL=RUN``: a run folder with run.json and predictions/ (label: the run's --name, else its
    model's name)."""
    label, sep, folder = spec.partition("=")
    if not sep:
        label, folder = "", spec
    from h2r_bench import safejson
    from h2r_bench.text import check_name

    folder_path = Path(folder)
    record_path = folder_path / "run.json"
    if not record_path.is_file():
        raise H2RError(f"--runs {spec}: {record_path} not found (give a folder written by `h2r-bench run`)")
    try:
        record = safejson.load_path(record_path)
    except (safejson.JSONProblems, OSError) as err:
        raise H2RError(f"{record_path}: not a readable run record ({err})") from None
    missing = [k for k in ("model", "mode", "split", "manifest_hash")
               if not isinstance(record, dict) or not isinstance(record.get(k), str) or not record[k]]
    if missing:
        raise H2RError(f"{record_path}: the run record lacks {', '.join(missing)} (write it with `h2r-bench run`)")
    if not (folder_path / "predictions").is_dir():
        raise H2RError(f"--runs {spec}: {folder_path / 'predictions'} not found")
    default = record.get("name") if isinstance(record.get("name"), str) and record.get("name") else record["model"]
    return RunRef(check_name(label or default, "--runs LABEL"), folder_path, record["model"], record["mode"],
                  record["split"], record["manifest_hash"])


def _encode(frames, out_dir: Path) -> str:
    from h2r_bench.video import write_video

    name = f"{secrets.token_hex(8)}.mp4"
    write_video(out_dir / name, frames, fps=8, lossless=False)
    return f"{MEDIA_DIR}/{name}"


def _png(image, out_dir: Path) -> str:
    from PIL import Image

    name = f"{secrets.token_hex(8)}.png"
    Image.fromarray(image).save(out_dir / name, format="PNG")  # PIL writes no text chunks unless asked
    return f"{MEDIA_DIR}/{name}"


def is_oracle(ref: RunRef) -> bool:
    """The run's model reads the reference video: its registered class says so, or its metrics.json does."""
    from h2r_bench.errors import ModelError
    from h2r_bench.models import model_class

    try:
        if model_class(ref.model).uses_reference:
            return True
    except ModelError:  # a plugin that is not installed here: its metrics.json still says
        pass
    try:
        return json.loads((ref.folder / "metrics.json").read_text()).get("model", {}).get("oracle") is True
    except (OSError, ValueError, AttributeError):
        return False


def make_study(runs: list[str], kind: str, out: Path, *, limit: int | None = None, seed: int = 0,
               split_override: str | None = None, progress: bool = True, allow_oracle: bool = False) -> dict[str, Any]:
    """Write ``out/page/`` and ``out/key.json``; returns the public study (study.json's content).

    ``out`` must be new (or empty); it is written under a temporary name and appears only when complete.
    The key records the sha256 of every rated prediction file, which binds the scores to those videos.
    A run of an oracle (the reference video itself) is refused unless ``allow_oracle``: raters would
    score the reference, not a method.
    """
    from h2r_bench.predictions import finished_clips
    from h2r_bench.splits import resolve_split

    from h2r_bench.checks import at_least
    from h2r_bench.dataset.outputs import STUDY, check_out, staged

    if kind not in KINDS:
        raise H2RError(f"--kind must be one of {', '.join(KINDS)}, got {kind!r}")
    at_least("--limit", limit, 1, why=" (omit it for every clip)")
    check_out(out, kind=STUDY)  # a new folder (or an empty one): a study is never replaced
    spec = KINDS[kind]
    refs = [parse_run(r) for r in runs]
    if not refs or (kind == "preference" and len(refs) < 2):
        raise H2RError(f"--runs: a {kind} study needs {'at least two runs' if kind == 'preference' else 'a run'}")
    oracles = [r for r in refs if is_oracle(r)]
    if oracles and not allow_oracle:
        raise H2RError(f"--runs {oracles[0].folder}: {oracles[0].model} is an oracle (it returns the reference video), "
                       "so raters would judge the reference itself; leave it out, or pass --allow-oracle to rate it "
                       "as a ceiling")
    labels = [r.label for r in refs]
    if len(set(labels)) != len(labels):
        dup = sorted({x for x in labels if labels.count(x) > 1})
        raise H2RError(f"--runs: two runs are both {', '.join(dup)}; name them LABEL=RUN")
    hashes = {r.manifest_hash for r in refs}
    if len(hashes) != 1:
        raise H2RError("--runs: the runs are on different splits or split versions: "
                       + ", ".join(f"{r.label}: {r.split} {r.manifest_hash[:19]}" for r in refs))
    split = resolve_split(split_override or refs[0].split)
    if split.manifest_hash != refs[0].manifest_hash:
        raise H2RError(f"split {split.name} on disk has manifest {split.manifest_hash[:19]}..., the runs "
                       f"{refs[0].manifest_hash[:19]}...")
    done = [finished_clips(r.folder / "predictions") for r in refs]
    clip_ids = [c for c in split.clip_ids if all(c in d for d in done)]
    if not clip_ids:
        raise H2RError("--runs: no clip has a prediction in every run")
    clip_ids = clip_ids[:limit] if limit else clip_ids
    with staged(out) as tmp:  # everything under .OUT.tmp-PID, renamed into place when complete
        return _write_study(tmp, refs, split, spec, kind, clip_ids, seed, progress)


def _write_study(out: Path, refs: list[RunRef], split, spec, kind: str, clip_ids: list[str], seed: int,
                 progress: bool) -> dict[str, Any]:
    from h2r_bench.dataset import layout as dl
    from h2r_bench.dataset.loader import PairedClipDataset
    from h2r_bench.predictions import load_prediction, prediction_hashes

    media = out / PAGE_DIR / MEDIA_DIR
    media.mkdir(parents=True)
    rated = {r.label: prediction_hashes(r.folder / "predictions", clip_ids) for r in refs}

    rng = random.Random(seed)
    dataset = PairedClipDataset(split.root)
    if spec.binary:  # one item per (clip, method), methods in a random order within each clip
        units = [(c, r) for c in clip_ids for r in rng.sample(refs, len(refs))]
    else:
        units = [(c, None) for c in clip_ids]
    demos: dict[str, str] = {}
    made: list[tuple[dict[str, Any], dict[str, Any]]] = []
    # Decode in split order (the clip reader reads forward), then shuffle the items.
    for clip_id, ref in tqdm(units, desc=f"{kind} study", unit="item", disable=not progress):
        if clip_id not in demos:
            demos[clip_id] = _encode(dataset.video(clip_id, dl.HUMAN_KEY), media)
        item: dict[str, Any] = {"kind": kind, "demo": demos[clip_id]}
        if spec.shows_reference:
            item["reference"] = _png(dataset.video(clip_id, dl.ROBOT_KEY)[0], media)
        shown = [ref] if ref is not None else list(refs)
        rng.shuffle(shown)
        candidates = {}
        item["candidates"] = []
        for r in shown:
            cand_id = f"c-{secrets.token_hex(4)}"
            video = _encode(load_prediction(r.folder / "predictions", clip_id), media)
            item["candidates"].append({"id": cand_id, "video": video})
            candidates[cand_id] = r.label
        made.append((item, {"clip_id": clip_id, "candidates": candidates}))
    rng.shuffle(made)
    items: list[dict[str, Any]] = []
    key_items: dict[str, dict[str, Any]] = {}
    for n, (item, secret) in enumerate(made, 1):
        item_id = f"item-{n:04d}"
        items.append({"item": item_id, **item})
        key_items[item_id] = secret
    study_id = f"study-{secrets.token_hex(6)}"
    public = {"format": STUDY_FORMAT, "format_version": 1, "study": study_id, "kind": kind, "question": spec.question,
              "choices": list(spec.choices), "items": items}
    key = {"format": KEY_FORMAT, "format_version": 1, "study": study_id, "kind": kind, "split": split.name,
           "manifest_hash": split.manifest_hash, "seed": seed,
           "methods": {r.label: {"run": str(r.folder), "model": r.model, "mode": r.mode, "predictions": rated[r.label]}
                       for r in refs},
           "items": key_items}
    write_json_atomic(out / PAGE_DIR / STUDY_FILE, public)
    from h2r_bench.study.page import render_page

    write_text_atomic(out / PAGE_DIR / "index.html", render_page(public))
    write_json_atomic(out / KEY_FILE, key)
    stamp = time.time()
    for path in (out / PAGE_DIR).rglob("*"):  # one timestamp for all: the write order would tell methods apart
        os.utime(path, (stamp, stamp))
    return public
