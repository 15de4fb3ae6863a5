"""Score one rank's shard of clips with everything that is not the I3D forward overlapped with it.

The evaluator's one unavoidable cost is the Kinetics I3D forward (one or two per clip: the
generated video, and the reference when its features are not cached). Everything else runs in
prefetch worker threads while the network works on the previous clip: decoding the prediction and
the reference (PyAV), the worker-thread scorers (PSNR / SSIM / MSE with numpy + OpenCV, the optical
flow of the motion metrics, the pose estimator's read of the trajectory metrics), the bilinear resize
to the network's input (OpenCV), the feature-cache lookups and writes. PyAV, OpenCV and numpy's large array ops
release the GIL, so the threads really run beside torch.

Thread budget (:func:`thread_budget`), on purpose:

* ``cpu`` device: torch keeps its intra-op threads (all cores by default, or ``OMP_NUM_THREADS``)
  for the forward; **one** prefetch worker with OpenCV and the decoders single-threaded. Its work
  (~0.5 CPU-s per clip against ~2 x 1 s of forward) fits in the gaps a 2-thread forward leaves, and
  one worker keeps the reference file's decoding sequential.
* accelerator: the forward needs little CPU, so torch gets 1 thread and the prefetch workers get the
  remaining cores; the pixel metrics and the resize run on the device (float64 separable SSIM,
  integer MSE: the same numbers), so the CPU only decodes.

At most ``depth`` clips are in flight (bounded queue), and the pages of what each clip freed are handed back to the
system after it (``_release_freed_memory``), so memory stays flat in the number of clips.
"""

from __future__ import annotations

import os
import threading
from collections import deque
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from h2r_bench.predictions import load_prediction
from h2r_bench.video import frames_key


@dataclass(frozen=True)
class ThreadBudget:
    """How the cores are split between the I3D forward and the prefetch workers."""

    torch_threads: int
    workers: int
    decode_threads: int  # per decoder (PyAV / FFmpeg)
    opencv_threads: int  # OpenCV's pool, process-wide
    pixel_on_device: bool  # PSNR / SSIM / MSE and the resize on the accelerator instead of in the workers


def thread_budget(device: str, torch_threads: int) -> ThreadBudget:
    """The split of :mod:`this module's docstring <h2r_bench.scoring>` for ``device``."""
    cpus = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    if device.startswith("cpu"):
        return ThreadBudget(torch_threads, workers=1, decode_threads=1, opencv_threads=1, pixel_on_device=False)
    return ThreadBudget(1, workers=max(1, cpus - 1), decode_threads=1, opencv_threads=1, pixel_on_device=True)


def ordered_prefetch(
    pool: ThreadPoolExecutor, fn: Callable[[Any], Any], items: Iterable[Any], depth: int
) -> Iterator[Any]:
    """``map(fn, items)`` on ``pool`` with at most ``depth`` results in flight, yielded in order.

    The first ``depth`` items are submitted at once (before the first ``next``), so their work starts
    while the caller still sets up (e.g. loads the network). A worker's exception is raised at its
    item; closing the generator cancels what is queued.
    """
    pending: deque[Future] = deque()
    it = iter(items)
    for item in it:
        pending.append(pool.submit(fn, item))
        if len(pending) >= depth:
            break

    def results() -> Iterator[Any]:
        try:
            while pending:
                result = pending.popleft().result()
                for item in it:
                    pending.append(pool.submit(fn, item))
                    break
                yield result
        finally:
            for future in pending:
                future.cancel()

    return results()


@dataclass
class ClipWork:
    """One clip made ready for the network by a prefetch worker."""

    position: int
    clip_id: str
    pred: np.ndarray | None  # (T, H, W, 3) uint8; kept when the main thread still needs it
    ref: np.ndarray | None
    values: dict[str, float]  # what the worker-thread scorers computed (pixel, motion, trajectory, ...)
    real: np.ndarray | None  # cached reference features (400,), or None: the reference goes through I3D
    fake: np.ndarray | None  # cached features of these exact generated frames, or None: they go through I3D
    fake_key: str  # sha256 of the generated frames (the generated features' cache key)
    inputs: np.ndarray | None  # (0-2, T, 224, 224, 3) float32 network inputs: [generated if not cached] [, reference]


@dataclass
class ShardScores:
    """Per-clip values, in the order the shard was given, and both feature sets."""

    positions: np.ndarray  # (n,) int64: manifest positions
    values: np.ndarray  # (n, C) float64, columns as given
    real: np.ndarray  # (n, 400) float64
    fake: np.ndarray  # (n, 400) float64


def score_shard(
    pred_dir: Path, split, shard: list[str], position: dict[str, int], *, make_extractor: Callable[[], Any], cache,
    cache_key: str, scorers: list, columns: list[str], budget: ThreadBudget, resample: bool = False,
    progress: bool = True,
) -> ShardScores:
    """Scores and features of ``shard`` (clip ids), the forward in this thread, the rest in the workers.

    ``scorers`` (``score(clip_id, pred, ref) -> {column: value}``) run in the prefetch workers unless their
    ``thread`` is ``"main"`` (models that want this thread's torch, e.g. CLIP); ``columns`` name every value
    kept, in order. ``make_extractor()`` (the I3D load, ~1.5 s) runs after the first clips are handed to the
    workers.
    """
    from h2r_bench.metrics.fvd import as_network_input, i3d_input

    on_main = [s for s in scorers if getattr(s, "thread", "worker") == "main"]
    in_worker = [s for s in scorers if s not in on_main and not (budget.pixel_on_device and s.group == "pixel")]
    keep_frames = bool(on_main) or budget.pixel_on_device
    local = threading.local()  # one split reader per worker (a reader holds open files and a position)

    def dataset():
        if not hasattr(local, "dataset"):
            from h2r_bench.dataset.loader import PairedClipDataset

            local.dataset = PairedClipDataset(split.root, decode_threads=budget.decode_threads)
        return local.dataset

    def prepare(clip_id: str) -> ClipWork:
        pred = load_prediction(pred_dir, clip_id, resample=resample, threads=budget.decode_threads)
        ref = dataset().video(clip_id)
        real = cache.get(cache_key, clip_id)
        fake_key = frames_key(pred)
        fake = cache.get(GENERATED, fake_key)
        values: dict[str, float] = {}
        for scorer in in_worker:
            values.update(scorer.score(clip_id, pred, ref))
        inputs = None
        if not budget.pixel_on_device:
            todo = [v for v, cached in ((pred, fake), (ref, real)) if cached is None]
            inputs = np.empty((len(todo), *i3d_shape(pred)), np.float32)
            for k, video in enumerate(todo):
                i3d_input(video, out=inputs[k])
        return ClipWork(position[clip_id], clip_id, pred if keep_frames else None, ref if keep_frames else None,
                        values, real, fake, fake_key, inputs)

    import cv2
    import torch

    previous_cv, previous_torch = cv2.getNumThreads(), torch.get_num_threads()
    cv2.setNumThreads(budget.opencv_threads)
    torch.set_num_threads(budget.torch_threads)
    n = len(shard)
    positions = np.empty(n, np.int64)
    values = np.empty((n, len(columns)), np.float64)
    writes: list[Future] = []
    try:
        with ThreadPoolExecutor(budget.workers, thread_name_prefix="h2r-prefetch") as pool:
            bar = tqdm(total=n, desc=f"evaluating {split.name}", unit="clip", disable=not progress)
            works = ordered_prefetch(pool, prepare, shard, depth=budget.workers)  # + the one in the forward
            extractor = make_extractor()  # while the first clip decodes
            real_feats = np.empty((n, extractor.feature_dim), np.float64)
            fake_feats = np.empty((n, extractor.feature_dim), np.float64)
            for i, work in enumerate(works):
                row = dict(work.values)
                if budget.pixel_on_device:
                    pixel, feats = _on_device(work, extractor)
                    row.update(pixel)
                else:
                    feats = extractor.forward(as_network_input(work.inputs)) if len(work.inputs) else []
                feats = iter(feats)  # the forward's rows: generated (unless cached), then reference (unless cached)
                fake = work.fake if work.fake is not None else next(feats)
                real = work.real if work.real is not None else next(feats)
                if work.real is None:
                    writes.append(pool.submit(cache.put, cache_key, work.clip_id, real))
                if work.fake is None:
                    writes.append(pool.submit(cache.put, GENERATED, work.fake_key, fake))
                for scorer in on_main:
                    row.update(scorer.score(work.clip_id, work.pred, work.ref))
                positions[i], real_feats[i], fake_feats[i] = work.position, real, fake
                values[i] = [row[c] for c in columns]
                _release_freed_memory()
                bar.update()
            bar.close()
            for future in writes:
                future.result()  # a failed cache write is an error, not a silent miss next time
    finally:
        cv2.setNumThreads(previous_cv)
        torch.set_num_threads(previous_torch)
    return ShardScores(positions, values, real_feats, fake_feats)


def _release_freed_memory() -> None:
    """Hand the pages of freed blocks back to the system (glibc ``malloc_trim``; a no-op elsewhere)."""
    global _TRIM
    if _TRIM is None:
        import ctypes
        import ctypes.util

        try:
            _TRIM = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6").malloc_trim
        except (OSError, AttributeError):
            _TRIM = False
    if _TRIM:
        _TRIM(0)


_TRIM = None


GENERATED = "generated"  # the feature cache's namespace for generated clips, keyed by their frames' sha256


def i3d_shape(frames: np.ndarray) -> tuple[int, int, int, int]:
    from h2r_bench.metrics.i3d import INPUT_SIZE

    return (len(frames), INPUT_SIZE, INPUT_SIZE, 3)


def _on_device(work: ClipWork, extractor) -> tuple[dict[str, float], np.ndarray]:
    """Pixel metrics and features with the frames on the extractor's device (accelerator path)."""
    import torch

    from h2r_bench.metrics.fvd import preprocess_videos
    from h2r_bench.metrics.pixel import pixel_metrics_torch

    device = extractor.device
    pred = torch.from_numpy(work.pred).to(device, non_blocking=True)
    ref = torch.from_numpy(work.ref).to(device, non_blocking=True)
    pixel = pixel_metrics_torch(pred, ref)
    todo = [v for v, cached in ((pred, work.fake), (ref, work.real)) if cached is None]
    return pixel, extractor.forward(preprocess_videos(torch.stack(todo))) if todo else []


# --------------------------------------------------------------------------------------------------
# Gathering across processes (torch.distributed directly; gloo on CPU, nccl on GPUs)


def gather_shards(scores: ShardScores, device: str) -> ShardScores:
    """Every rank's :class:`ShardScores` concatenated in rank order (identity without torch.distributed)."""
    import torch
    import torch.distributed as dist

    if not (dist.is_available() and dist.is_initialized()) or dist.get_world_size() == 1:
        return scores
    width = scores.values.shape[1]
    packed = np.concatenate([scores.positions[:, None].astype(np.float64), scores.values, scores.real, scores.fake], 1)
    on = torch.device(device) if dist.get_backend() == "nccl" else torch.device("cpu")
    local = torch.from_numpy(packed).to(on)
    sizes = [torch.zeros(1, dtype=torch.int64, device=on) for _ in range(dist.get_world_size())]
    dist.all_gather(sizes, torch.tensor([len(local)], dtype=torch.int64, device=on))
    longest = max(int(s) for s in sizes)
    padded = torch.zeros((longest, packed.shape[1]), dtype=torch.float64, device=on)
    padded[: len(local)] = local
    parts = [torch.empty_like(padded) for _ in sizes]
    dist.all_gather(parts, padded)
    rows = torch.cat([part[: int(size)] for part, size in zip(parts, sizes)]).cpu().numpy()
    dim = scores.real.shape[1]
    return ShardScores(rows[:, 0].astype(np.int64), rows[:, 1 : 1 + width], rows[:, 1 + width : 1 + width + dim],
                       rows[:, 1 + width + dim :])
