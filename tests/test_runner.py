"""The runner end to end on a synthetic split: floors, oracle, resume after SIGKILL, two processes."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from h2r_bench.dataset.writer import write_paired_dataset
from h2r_bench.errors import ModelError
from h2r_bench.leaderboard.manifests import manifest_record
from h2r_bench.leaderboard.validate import validate_file
from h2r_bench.results import load_metrics
from h2r_bench.runner import RunConfig, run
from h2r_bench.splits import resolve_split
from h2r_bench.synthetic import synthetic_clips

NUM_CLIPS = 4


@pytest.fixture(scope="module")
def split_root(tmp_path_factory) -> Path:
    return write_paired_dataset(tmp_path_factory.mktemp("split") / "synthetic", synthetic_clips(NUM_CLIPS),
                                "h2r-bench/synthetic", split="synthetic/test", progress=False)


@pytest.fixture(scope="module")
def runs(split_root, tmp_path_factory):
    out = tmp_path_factory.mktemp("runs")
    results = {}
    for name in ("ground-truth", "copy-human"):
        results[name] = run(RunConfig(model=name, split=str(split_root), out=out / name, progress=False))
        results[name]["_folder"] = out / name  # test bookkeeping, not part of the result
    return results


def numbers(result: dict) -> dict:
    """What must agree between two runs of the same model on the same split."""
    return json.loads(json.dumps({"per_clip": result["per_clip"], "aggregates": result["aggregates"]}))


def test_ground_truth_is_perfect(runs):
    agg = runs["ground-truth"]["aggregates"]
    assert agg["mse"]["value"] == 0.0 and agg["ssim"]["value"] == pytest.approx(1.0, abs=1e-6)
    assert agg["psnr"]["value"] == runs["ground-truth"]["psnr_cap_db"] == 100.0
    assert abs(agg["fvd"]["value"]) < 1e-3
    assert runs["ground-truth"]["model"]["oracle"] is True


def test_copy_human_is_worse_on_every_metric(runs):
    gt, ch = runs["ground-truth"]["aggregates"], runs["copy-human"]["aggregates"]
    assert ch["mse"]["value"] > gt["mse"]["value"] and ch["psnr"]["value"] < gt["psnr"]["value"]
    assert ch["ssim"]["value"] < gt["ssim"]["value"] and ch["fvd"]["value"] > gt["fvd"]["value"] + 1.0
    for agg in ch.values():
        if agg and agg.get("ci95"):
            assert agg["ci95"][0] <= agg["value"] <= agg["ci95"][1]


def test_outputs_and_submission_validate(runs, split_root):
    from h2r_bench.leaderboard.features import encode_features

    split = resolve_split(split_root)
    for result in runs.values():
        record = {**manifest_record(split.manifest), "features": encode_features(result["_features"]["reference"])}
        folder = result["_folder"]
        assert sorted(p.name for p in (folder / "predictions").iterdir()) == [f"{c}.mp4" for c in split.clip_ids]
        for file in ("metrics.json", "per_clip.jsonl", "submission.json", "preview.mp4", "metrics.png", "run.json"):
            assert (folder / file).stat().st_size > 0, file
        assert load_metrics(folder)["aggregates"] == json.loads(json.dumps(result["aggregates"]))
        submission = validate_file(folder / "submission.json", manifests={record["manifest_hash"]: record})
        assert submission["method"]["baseline"] is True  # built-in adapters are baselines


def test_unsupported_mode_is_refused(split_root, tmp_path):
    with pytest.raises(ModelError, match="model first-frame does not support mode 'h2r'; it supports hi2r"):
        run(RunConfig(model="first-frame", split=str(split_root), mode="h2r", out=tmp_path / "ff", progress=False))
    with pytest.raises(ModelError, match="unknown model 'copy-humn'. Did you mean copy-human"):
        run(RunConfig(model="copy-humn", split=str(split_root), out=tmp_path / "x", progress=False))


def _cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "h2r_bench.cli", *args]


def test_resume_after_sigkill_gives_the_same_numbers(split_root, runs, tmp_path):
    out = tmp_path / "killed"
    proc = subprocess.Popen(_cli("run", "--model", "copy-human", "--split", str(split_root), "--out", str(out),
                                 "--no-progress"), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline and proc.poll() is None:
        done = list((out / "predictions").glob("*.mp4")) if (out / "predictions").is_dir() else []
        if len(done) >= 2:
            break
        time.sleep(0.01)
    assert proc.poll() is None, "the run ended before it could be killed"
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    at_kill = len(list((out / "predictions").glob("*.mp4")))
    assert 2 <= at_kill <= NUM_CLIPS and not (out / "metrics.json").exists()
    refused = subprocess.run(_cli("run", "--model", "copy-human", "--split", str(split_root), "--out", str(out)),
                             capture_output=True, text=True)
    assert refused.returncode == 2 and "pass --resume" in refused.stderr
    resumed = subprocess.run(_cli("run", "--model", "copy-human", "--split", str(split_root), "--out", str(out),
                                  "--resume", "--no-progress"), capture_output=True, text=True)
    assert resumed.returncode == 0, resumed.stderr
    assert numbers(load_metrics(out)) == numbers(runs["copy-human"])


def test_two_processes_equal_one(split_root, runs, tmp_path):
    out = tmp_path / "ddp"
    env = dict(os.environ)
    proc = subprocess.run([sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc-per-node", "2",
                           "-m", "h2r_bench.cli", "run", "--model", "copy-human", "--split", str(split_root),
                           "--out", str(out), "--no-progress"], capture_output=True, text=True, env=env, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    result = load_metrics(out)
    assert result["environment"]["world_size"] == 2
    single = numbers(runs["copy-human"])
    # torchrun sets OMP_NUM_THREADS=1: float32 convolutions (SSIM, I3D) sum in another order than the
    # 2-thread single process, so values agree to float32 rounding, not bit for bit.
    for mine, ref in zip(result["per_clip"], single["per_clip"], strict=True):
        assert mine.pop("clip_id") == ref.pop("clip_id") and mine == pytest.approx(ref, rel=1e-6)
    for name, agg in single["aggregates"].items():
        if agg is None or agg.get("value") is None:
            assert result["aggregates"][name] == agg
        else:
            assert result["aggregates"][name]["value"] == pytest.approx(agg["value"], rel=1e-6)
            assert result["aggregates"][name]["ci95"] == pytest.approx(agg["ci95"], rel=1e-5)
