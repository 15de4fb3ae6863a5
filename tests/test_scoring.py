"""The evaluator's overlapped pipeline: ordered prefetch, the lean import path, the ``_features`` contract."""

from __future__ import annotations

import json
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from h2r_bench.scoring import ShardScores, gather_shards, ordered_prefetch, thread_budget


def test_ordered_prefetch_keeps_order_bounds_depth_and_raises_at_the_item():
    from concurrent.futures import ThreadPoolExecutor

    in_flight, peak, lock = [0], [0], threading.Lock()

    def work(i):
        with lock:
            in_flight[0] += 1
            peak[0] = max(peak[0], in_flight[0])
        time.sleep(0.01 * (i % 3))  # later items may finish first
        with lock:
            in_flight[0] -= 1
        if i == 7:
            raise KeyError("clip 7")
        return i * i

    with ThreadPoolExecutor(3) as pool:
        got = []
        with pytest.raises(KeyError, match="clip 7"):
            for value in ordered_prefetch(pool, work, range(20), depth=2):
                got.append(value)
    assert got == [i * i for i in range(7)]
    assert peak[0] <= 2


def test_thread_budget_splits_the_cores_on_purpose():
    cpu = thread_budget("cpu", torch_threads=2)
    assert (cpu.torch_threads, cpu.workers, cpu.opencv_threads, cpu.decode_threads) == (2, 1, 1, 1)
    assert not cpu.pixel_on_device
    gpu = thread_budget("cuda:0", torch_threads=2)
    assert gpu.torch_threads == 1 and gpu.pixel_on_device and gpu.workers >= 1


def test_gather_without_torch_distributed_is_identity():
    scores = ShardScores(np.arange(3), np.ones((3, 2)), np.zeros((3, 4)), np.ones((3, 4)))
    assert gather_shards(scores, "cpu") is scores


_EVAL_IN_A_FRESH_PROCESS = """
import json, sys, time
t0 = time.perf_counter()
from pathlib import Path
from h2r_bench.dataset.loader import PairedClipDataset
from h2r_bench.evaluate import EvalConfig, evaluate
from h2r_bench.predictions import write_prediction
from h2r_bench.splits import resolve_split
split = resolve_split("sim-h2r/tiny")
ids = split.clip_ids[:2]  # FVD needs two
dataset = PairedClipDataset(split.root)
out = Path(sys.argv[1])
for clip_id in ids:
    write_prediction(out / "pred", clip_id, dataset.clip(clip_id).human)
result = evaluate(out / "pred", split, config=EvalConfig(cache_dir=out / "cache", progress=False,
                  bootstrap_samples=10, fvd_bootstrap_samples=0), clip_ids=ids)
feats = result["_features"]
print(json.dumps({
    "heavy": sorted(m for m in ("torchmetrics", "matplotlib", "transformers", "torchvision", "torch._dynamo",
                                "lerobot", "scipy.signal") if m in sys.modules),
    "shapes": {k: list(v.shape) for k, v in feats.items()}, "dtypes": sorted({str(v.dtype) for v in feats.values()}),
    "ssim": result["aggregates"]["ssim"]["value"]}))
"""


def test_eval_path_imports_no_heavy_libraries_and_returns_features(tmp_path):
    """Two clips through the real evaluator in a fresh interpreter (4 I3D forwards)."""
    from h2r_bench.results import load_metrics, write_metrics

    proc = subprocess.run([sys.executable, "-c", _EVAL_IN_A_FRESH_PROCESS, str(tmp_path)], capture_output=True,
                          text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    report = json.loads(proc.stdout.strip().splitlines()[-1])
    assert report["heavy"] == []  # no torchmetrics / matplotlib / transformers on the evaluation path
    assert report["shapes"] == {"generated": [2, 400], "reference": [2, 400]} and report["dtypes"] == ["float32"]
    assert 0 < report["ssim"] < 1
    # `_features` never reaches metrics.json
    write_metrics({"format": "h2r-bench.metrics", "per_clip": [], "_features": {"generated": np.zeros((1, 400))}},
                  tmp_path / "out")
    assert "_features" not in load_metrics(tmp_path / "out")
