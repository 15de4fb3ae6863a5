"""``h2r-bench run``: generate every clip of a split with a model, evaluate, write the results.

Layout of a run folder::

    OUT/
    ├── run.json            what was run (model and its options, split, manifest hash, mode, seed, limit)
    ├── predictions/        <clip_id>.mp4, each written atomically (lossless H.264 RGB)
    ├── metrics.json        numbers with 95% bootstrap intervals (+ per_clip.jsonl)
    ├── submission.json     the leaderboard entry (validated by `h2r-bench leaderboard validate`)
    ├── preview.mp4         human | generated | reference, for a few clips
    └── metrics.png         per-clip metric distributions

A finished clip is one whose prediction file exists and decodes to the protocol, so ``--resume``
after any interruption (SIGKILL included) generates only the rest (and any truncated file again) and
ends with the same numbers. Arguments are checked before any work; rank 0 holds a lock on ``OUT``
for the whole run (a second run into it is refused, naming the holder) and removes what killed
runs left behind (temporary files of dead processes). Under ``torchrun`` each
rank generates every ``world_size``-th clip and the metrics are gathered through torch.distributed.
"""

from __future__ import annotations

import json
import logging
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from tqdm import tqdm

from h2r_bench.atomic import FolderLock, clean_stale, write_json_atomic
from h2r_bench.checks import at_least, writable_folder
from h2r_bench.dataset import layout
from h2r_bench.dataset.loader import PairedClipLoader
from h2r_bench.diagnostics import merge_diagnostics, write_clip_diagnostics
from h2r_bench.errors import ClipsFailedError, H2RError, ModelError, PredictionError
from h2r_bench.evaluate import EvalConfig, evaluate
from h2r_bench.models import MODES, ModelInput, model_class
from h2r_bench.predictions import check_finished, finished_clips, prediction_path, write_prediction
from h2r_bench.protocol import clip_seed
from h2r_bench.results import write_metrics
from h2r_bench.splits import DEFAULT_SPLIT, resolve_split
from h2r_bench.text import redact_values

log = logging.getLogger(__name__)
RUN_FILE = "run.json"


@dataclass
class RunConfig:
    model: str
    split: str = DEFAULT_SPLIT
    name: str | None = None  # the method's name on the board (default: the model's); names the default --out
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

    def check(self) -> None:
        """Refuse out-of-range numbers before anything is loaded or written (``ArgumentError``)."""
        at_least("--limit", self.limit, 1, why=" (omit it for every clip)")
        at_least("--batch-size", self.batch_size, 1)
        at_least("--seed", self.seed, 0, maximum=2**32 - 1)
        at_least("--preview-clips", self.preview_clips, 0)
        if self.name is not None:
            from h2r_bench.text import check_name

            self.name = check_name(self.name, "--name")
        if self.out is not None:
            writable_folder(self.out)


def default_out(split: str, model: str, mode: str, tag: str = "") -> Path:
    """``runs/<split>/<model>[-<tag>]-<mode>``; ``tag`` names the model options that change its output."""
    import re

    stem = re.sub(r"[^A-Za-z0-9._-]+", "_", model)  # a method name may hold spaces or slashes
    return Path("runs") / split.replace("/", "_") / f"{stem}{'-' + tag if tag else ''}-{mode}"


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


def _failures_anywhere(world_size: int, count: int) -> bool:
    if world_size == 1:
        return count > 0
    import torch.distributed as dist

    counts: list[int] = [0] * world_size
    dist.all_gather_object(counts, count)
    return any(counts)


def _check_run_file(out: Path, record: dict[str, Any], resume: bool) -> None:
    path = out / RUN_FILE
    if not path.is_file():
        pred_dir = out / "predictions"
        if pred_dir.is_dir() and any(not p.name.startswith(".") for p in pred_dir.iterdir()):
            raise H2RError(f"{out}: has predictions but no {RUN_FILE}, so they were not made by a run of h2r-bench; "
                           "evaluate them with `h2r-bench eval --pred` or choose another --out")
        return
    previous = json.loads(path.read_text())
    if not resume:
        state = "finished" if (out / "metrics.json").is_file() else "unfinished"
        raise H2RError(f"{out}: a run is already here ({state}, model {previous.get('model')}); pass --resume to "
                       "continue or re-evaluate it, or --out DIR for a new run")
    differs = [k for k in record if previous.get(k) != record[k]]
    if differs:
        shown = ", ".join(f"{k}: {previous.get(k)!r} -> {record[k]!r}" for k in differs)
        raise H2RError(f"{path}: --resume with different settings ({shown}); use another --out")


def run(config: RunConfig) -> dict[str, Any] | None:
    """Generate, evaluate and write a run; returns metrics.json's dict on rank 0.

    Every argument, the model's options and the run folder are checked before the model loads.
    """
    config.check()
    split = resolve_split(config.split)
    split.require_robot("evaluate against")  # an argument error: before torch.distributed and the model
    clip_ids = split.clip_ids[: config.limit] if config.limit else split.clip_ids
    cls = model_class(config.model)
    model_args = cls.check_options(config.model_args)
    mode = config.mode or ("h2r" if "h2r" in cls.modes else sorted(cls.modes)[0])
    if mode not in MODES:
        raise ModelError(f"--mode must be one of {', '.join(MODES)}, got {mode!r}")
    if mode not in cls.modes:
        raise ModelError(f"model {cls.name} does not support mode {mode!r}; it supports {', '.join(sorted(cls.modes))}")
    out = Path(config.out or default_out(split.name, config.name or cls.name, mode, cls.output_tag(model_args)))
    writable_folder(out)
    record = {"model": cls.name, "model_args": redact_values(model_args), "split": split.name,
              "manifest_hash": split.manifest_hash, "mode": mode, "seed": config.seed, "limit": config.limit,
              "name": config.name}
    _check_run_file(out, record, config.resume)  # again under the lock; here before the model loads
    rank, world = _distributed()
    device = _rank_device(config.device)
    if rank == 0:
        log.info("run folder %s", out)
    model = cls(device=device, **model_args)
    if rank != 0:
        return _run_in(out, config, split, model, mode, clip_ids, record, rank, world, device)
    with FolderLock(out, f"h2r-bench run --model {model.name}"):
        return _run_in(out, config, split, model, mode, clip_ids, record, rank, world, device)


def _run_in(out: Path, config: RunConfig, split, model, mode: str, clip_ids: list[str], record: dict[str, Any],
            rank: int, world: int, device: str) -> dict[str, Any] | None:
    pred_dir = out / "predictions"
    if rank == 0:
        _check_run_file(out, record, config.resume)
        for stale in clean_stale(out) + clean_stale(pred_dir):
            log.info("removed %s (left by a process that is gone)", stale)
        write_json_atomic(out / RUN_FILE, record)
    _barrier(world)

    shard = clip_ids[rank::world]
    broken = check_finished(pred_dir, shard)
    for clip_id, why in broken.items():
        log.warning("%s: %s; generating it again", prediction_path(pred_dir, clip_id), why)
        prediction_path(pred_dir, clip_id).unlink(missing_ok=True)
    done = finished_clips(pred_dir)
    todo = [c for c in shard if c not in done]
    if rank == 0 and len(todo) < len(shard):
        log.info("resuming: %d of %d clips already generated", len(shard) - len(todo), len(shard))
    loader = PairedClipLoader(split.root, batch_size=config.batch_size, clip_ids=todo, with_labels=model.uses_privileged)
    bar = tqdm(total=len(todo), desc=f"{model.name} on {split.name} ({mode})", unit="clip",
               disable=not config.progress or rank != 0)
    failed: dict[str, str] = {}
    for batch in loader:
        inputs = ModelInput.from_batch(batch, mode, [clip_seed(config.seed, c) for c in batch.clip_ids],
                                       with_reference=model.uses_reference, with_privileged=model.uses_privileged)
        try:
            videos = model.check_output(model.generate(inputs), inputs).cpu().numpy()
            made = dict(zip(batch.clip_ids, videos, strict=True))
        except ClipsFailedError as err:  # the model made some clips of the batch: keep them, list the rest
            failed.update(err.failures)
            made = {c: err.done[c] for c in batch.clip_ids if c in err.done and c not in err.failures}
        for clip_id, video in made.items():
            write_clip_diagnostics(out, clip_id, model.diagnostics(clip_id))  # before the prediction marks it done
            write_prediction(pred_dir, clip_id, video)
        bar.update(len(batch))
    bar.close()
    _barrier(world)
    if _failures_anywhere(world, len(failed)):  # every rank stops, not only the one whose clips failed
        listing = "\n  - ".join(f"{c}: {why}" for c, why in failed.items())
        where = f" on rank {rank} (each rank lists its own)" if world > 1 else ""
        raise H2RError(f"{len(failed)} of {len(todo)} clips failed{where}, the others are saved; rerun the same "
                       f"command with --resume to retry only these:\n  - {listing}")

    eval_config = EvalConfig(seed=config.seed, device=device, progress=config.progress)
    try:
        result = evaluate(pred_dir, split, config=eval_config, clip_ids=clip_ids, model_info=model.info(), mode=mode,
                          rank=rank, world_size=world)
    except PredictionError as err:  # the run wrote these files itself: --resample is no remedy
        raise PredictionError(err.folder, err.problems, hint=f"delete the files named above and rerun with --resume "
                              f"to generate them again") from None
    if rank != 0:
        return None
    result["run"] = {**record, "batch_size": config.batch_size, "world_size": world}
    result["_out"] = out  # in memory only, as "_features": where this run was written
    clip_meta = {row["clip_id"]: row.get("meta", {}) for row in layout.load_clips(split.root)}
    merge_diagnostics(result, out, check=lambda clip_id, d: model.check_diagnostics(d, clip_meta.get(clip_id, {})))
    write_metrics(result, out)
    _write_submission(result, model, out, config.name)
    _write_pictures(result, split, pred_dir, out, config.preview_clips)
    return result


def _write_submission(result: dict[str, Any], model, out: Path, name: str | None = None) -> None:
    from h2r_bench.leaderboard.submission import make_submission, write_submission

    baseline = type(model).__module__.startswith("h2r_bench.baselines")  # shipped with h2r-bench, not a submission
    weights = result["model"].get("weights")  # the board shows a row's notes: which weights made it
    method = {"name": name or model.name, "description": model.description, "url": None, "authors": None,
              "baseline": baseline, "notes": weights[:1000] if isinstance(weights, str) else None,
              "params": result["model"].get("params")}
    write_submission(make_submission(result, method), out / "submission.json")


def _write_pictures(result: dict[str, Any], split, pred_dir: Path, out: Path, preview_clips: int) -> None:
    from h2r_bench.report import plot_per_clip, write_preview

    plot_per_clip(result, out / "metrics.png")
    write_preview(split, pred_dir, [r["clip_id"] for r in result["per_clip"][:preview_clips]], out / "preview.mp4")


