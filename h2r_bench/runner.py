"""``h2r-bench run``: generate every clip of a split with a model, evaluate, write the results.

Layout of a run folder::

    OUT/
    ├── run.json            what was run (model and its options, split, manifest hash, mode, seed, limit)
    ├── predictions/        <clip_id>.mp4, each written atomically (lossless H.264 RGB)
    ├── metrics.json        numbers with 95% bootstrap intervals (+ per_clip.jsonl)
    ├── submission.json     the leaderboard entry (validated by `h2r-bench leaderboard validate`)
    ├── preview.mp4         human | generated | reference, for a few clips
    └── metrics.png         per-clip metric distributions

A finished clip is one whose prediction file exists, so ``--resume`` after any interruption
(SIGKILL included) generates only the rest and ends with the same numbers. Under ``torchrun`` each
rank generates every ``world_size``-th clip and the metrics are gathered through torch.distributed.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from tqdm import tqdm

from h2r_bench.atomic import write_json_atomic
from h2r_bench.dataset.loader import PairedClipLoader
from h2r_bench.errors import H2RError, ModelError
from h2r_bench.evaluate import EvalConfig, evaluate
from h2r_bench.models import MODES, ModelInput, load_model
from h2r_bench.predictions import finished_clips, write_prediction
from h2r_bench.results import write_metrics
from h2r_bench.splits import DEFAULT_SPLIT, resolve_split

log = logging.getLogger(__name__)
RUN_FILE = "run.json"
DIAGNOSTICS_DIR = "diagnostics"  # <clip_id>.json: a model's own per-clip failure counts (VideoModel.pop_diagnostics)


@dataclass
class RunConfig:
    model: str
    split: str = DEFAULT_SPLIT
    model_args: dict[str, Any] = field(default_factory=dict)
    mode: str | None = None
    out: Path | None = None
    limit: int | None = None
    batch_size: int = 1
    seed: int = 0
    resume: bool = False
    device: str = "cpu"
    preview_clips: int = 3
    progress: bool = True


def clip_seed(seed: int, clip_id: str) -> int:
    """Per-clip seed: independent of batch size, sharding and resume."""
    return int.from_bytes(hashlib.sha256(f"{seed}:{clip_id}".encode()).digest()[:4], "little")


def default_out(split: str, model: str, mode: str) -> Path:
    return Path("runs") / split.replace("/", "_") / f"{model}-{mode}"


def _distributed() -> tuple[int, int]:
    """(rank, world_size); initialises torch.distributed (gloo on CPU, nccl on GPU) under torchrun."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world == 1:
        return 0, 1
    import torch
    import torch.distributed as dist

    if not dist.is_initialized():
        dist.init_process_group("nccl" if torch.cuda.is_available() else "gloo")
    return dist.get_rank(), dist.get_world_size()


def _rank_device(device: str) -> str:
    """``cuda`` means this rank's own GPU (``LOCAL_RANK``) when several processes run."""
    local_rank = os.environ.get("LOCAL_RANK")
    return f"cuda:{local_rank}" if device == "cuda" and local_rank is not None else device


def _barrier(world_size: int) -> None:
    if world_size > 1:
        import torch.distributed as dist

        dist.barrier()


def _check_run_file(out: Path, record: dict[str, Any], resume: bool) -> None:
    path = out / RUN_FILE
    if not path.is_file():
        if resume and (out / "predictions").is_dir():
            raise H2RError(f"{out}: has predictions but no {RUN_FILE}; cannot tell what produced them")
        return
    previous = json.loads(path.read_text())
    if not resume:
        raise H2RError(f"{out}: a run is already here; pass --resume to continue it or choose another --out")
    differs = [k for k in record if previous.get(k) != record[k]]
    if differs:
        shown = ", ".join(f"{k}: {previous.get(k)!r} -> {record[k]!r}" for k in differs)
        raise H2RError(f"{path}: --resume with different settings ({shown}); use another --out")


def run(config: RunConfig) -> dict[str, Any] | None:
    """Generate, evaluate and write a run; returns metrics.json's dict on rank 0."""
    rank, world = _distributed()
    device = _rank_device(config.device)
    split = resolve_split(config.split)
    split.require_robot("evaluate against")
    model = load_model(config.model, device=device, **config.model_args)
    mode = config.mode or ("h2r" if "h2r" in model.modes else sorted(model.modes)[0])
    if mode not in MODES:
        raise ModelError(f"--mode must be one of {', '.join(MODES)}, got {mode!r}")
    if mode not in model.modes:
        raise ModelError(f"model {model.name} does not support mode {mode!r}; it supports {', '.join(sorted(model.modes))}")
    clip_ids = split.clip_ids[: config.limit] if config.limit else split.clip_ids
    out = Path(config.out or default_out(split.name, model.name, mode))
    pred_dir = out / "predictions"
    record = {"model": model.name, "model_args": config.model_args, "split": split.name,
              "manifest_hash": split.manifest_hash, "mode": mode, "seed": config.seed, "limit": config.limit}
    if rank == 0:
        _check_run_file(out, record, config.resume)
        out.mkdir(parents=True, exist_ok=True)
        write_json_atomic(out / RUN_FILE, record)
    _barrier(world)

    done = finished_clips(pred_dir)
    shard = clip_ids[rank::world]
    todo = [c for c in shard if c not in done]
    if rank == 0 and len(todo) < len(shard):
        log.info("resuming: %d of %d clips already generated", len(shard) - len(todo), len(shard))
    loader = PairedClipLoader(split.root, batch_size=config.batch_size, clip_ids=todo, with_labels=model.uses_privileged)
    bar = tqdm(total=len(todo), desc=f"{model.name} on {split.name} ({mode})", unit="clip",
               disable=not config.progress or rank != 0)
    for batch in loader:
        inputs = ModelInput.from_batch(batch, mode, [clip_seed(config.seed, c) for c in batch.clip_ids],
                                       with_reference=model.uses_reference, with_privileged=model.uses_privileged)
        videos = model.check_output(model.generate(inputs), inputs).cpu().numpy()
        for clip_id, video in zip(batch.clip_ids, videos, strict=True):
            diagnostics = model.pop_diagnostics(clip_id)
            if diagnostics is not None:  # written first: a finished prediction always has its diagnostics
                write_json_atomic(out / DIAGNOSTICS_DIR / f"{clip_id}.json", diagnostics)
            write_prediction(pred_dir, clip_id, video)
        bar.update(len(batch))
    bar.close()
    _barrier(world)

    eval_config = EvalConfig(seed=config.seed, device=device, progress=config.progress)
    result = evaluate(pred_dir, split, config=eval_config, clip_ids=clip_ids, model_info=model.info(), mode=mode,
                      rank=rank, world_size=world, diagnostics=load_diagnostics(out / DIAGNOSTICS_DIR, clip_ids, model, split))
    if rank != 0:
        return None
    result["run"] = {**record, "batch_size": config.batch_size, "world_size": world}
    write_metrics(result, out)
    _write_submission(result, model, out)
    _write_pictures(result, split, pred_dir, out, config.preview_clips)
    return result


def load_diagnostics(folder: Path, clip_ids: list[str], model=None, split=None) -> dict[str, dict[str, Any]] | None:
    """The per-clip diagnostics a model left in ``folder``, checked against the split's clip metadata (None: none)."""
    if not folder.is_dir():
        return None
    from h2r_bench.dataset import layout

    meta = {row["clip_id"]: row.get("meta", {}) for row in layout.load_clips(split.root)} if split is not None else {}
    found = {}
    for clip_id in clip_ids:
        path = folder / f"{clip_id}.json"
        if path.is_file():
            diagnostics = json.loads(path.read_text())
            if model is not None:
                diagnostics = model.check_diagnostics(diagnostics, meta.get(clip_id, {}))
            found[clip_id] = diagnostics
    return found or None


def _write_submission(result: dict[str, Any], model, out: Path) -> None:
    from h2r_bench.leaderboard.submission import make_submission, write_submission

    baseline = type(model).__module__.startswith("h2r_bench.baselines")  # shipped with h2r-bench, not a submission
    method = {"name": model.name, "description": model.description, "url": None, "authors": None, "baseline": baseline}
    write_submission(make_submission(result, method), out / "submission.json")


def _write_pictures(result: dict[str, Any], split, pred_dir: Path, out: Path, preview_clips: int) -> None:
    from h2r_bench.report import plot_per_clip, write_preview

    plot_per_clip(result, out / "metrics.png")
    write_preview(split, pred_dir, [r["clip_id"] for r in result["per_clip"][:preview_clips]], out / "preview.mp4")


