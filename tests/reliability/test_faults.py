"""Fault suite: kill -9 at random points, then rerun: equal outputs, no temporary files left; two runs at once."""

from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from h2r_bench.errors import FolderBusyError
from h2r_bench.runner import RunConfig, run

TINY = "sim-h2r/tiny"


def _cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "h2r_bench.cli", *args]


def _kill_after(cmd: list[str], delay: float) -> int:
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        proc.wait(timeout=delay)
    except subprocess.TimeoutExpired:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
    return proc.returncode


def _leftovers(*folders: Path) -> list[str]:
    return [p.name for folder in folders if folder.is_dir() for p in folder.iterdir() if ".tmp-" in p.name
            or ".old-" in p.name]


def test_two_runs_into_one_out_are_kept_apart(tmp_path):
    out = tmp_path / "run"
    first = subprocess.Popen(_cli("run", "--model", "copy-human", "--split", TINY, "--out", str(out), "--limit", "2",
                                  "--no-progress"), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        lock = out / ".h2r-bench.lock"
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and not (lock.is_file() and lock.stat().st_size):
            assert first.poll() is None, "the first run ended before the second could start"
            time.sleep(0.05)
        with pytest.raises(FolderBusyError, match=rf"in use by h2r-bench run --model copy-human \(pid {first.pid}"):
            run(RunConfig(model="copy-human", split=TINY, out=out, limit=2, resume=True, progress=False))
    finally:
        first.kill()
        first.wait()


@pytest.mark.slow
@pytest.mark.parametrize("seed", [1, 2])
def test_run_killed_at_a_random_point_resumes_to_the_same_numbers(tmp_path, seed):
    reference = run(RunConfig(model="copy-human", split=TINY, out=tmp_path / "ref", limit=2, progress=False))
    out = tmp_path / "killed"
    _kill_after(_cli("run", "--model", "copy-human", "--split", TINY, "--out", str(out), "--limit", "2",
                     "--no-progress"), random.Random(seed).uniform(2.0, 25.0))
    args = ["run", "--model", "copy-human", "--split", TINY, "--out", str(out), "--limit", "2", "--no-progress"]
    if (out / "run.json").exists():
        args.append("--resume")
    done = subprocess.run(_cli(*args), capture_output=True, text=True)
    if "a run is already here" in done.stderr:  # it had finished before the kill
        done = subprocess.run(_cli(*args, "--resume"), capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[-2000:]
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["per_clip"] == json.loads(json.dumps(reference["per_clip"]))
    assert not _leftovers(out, out / "predictions")


def _folder_source(root: Path) -> tuple[Path, Path]:
    from h2r_bench.synthetic import moving_shapes
    from h2r_bench.video import write_video

    for i in range(2):
        write_video(root / "human" / f"p{i}.mp4", moving_shapes(i), fps=8)
        write_video(root / "robot" / f"p{i}.mp4", moving_shapes(i, embodiment=1), fps=8)
    return root / "human", root / "robot"


def _split_summary(root: Path) -> list:
    from h2r_bench.dataset import layout

    return [(r["clip_id"], r["task"], r["episode_index"]) for r in layout.load_clips(root)]


@pytest.mark.slow
def test_convert_killed_at_random_points_then_rerun(tmp_path):
    human, robot = _folder_source(tmp_path / "src")
    cmd = ["data", "convert", "folders", "--human", str(human), "--robot", str(robot)]
    assert subprocess.run(_cli(*cmd, "--out", str(tmp_path / "ref")), capture_output=True).returncode == 0
    rng = random.Random(0)
    for attempt in range(3):
        out = tmp_path / f"out{attempt}"
        _kill_after(_cli(*cmd, "--out", str(out)), rng.uniform(1.0, 12.0))
        if not out.exists():  # killed before the rename: nothing partial is visible; run it again
            done = subprocess.run(_cli(*cmd, "--out", str(out)), capture_output=True, text=True)
            assert done.returncode == 0, done.stderr[-2000:]
        assert _split_summary(out) == [(c.replace("ref", out.name), t, e) for c, t, e in _split_summary(tmp_path / "ref")]
        assert not _leftovers(tmp_path)


@pytest.mark.slow
def test_build_sim_killed_then_rerun_is_deterministic(tmp_path):
    cmd = ["data", "build-sim", "--split", "sim-h2r/tiny", "--num-clips", "1"]
    assert subprocess.run(_cli(*cmd, "--out", str(tmp_path / "ref")), capture_output=True).returncode == 0
    out = tmp_path / "out"
    _kill_after(_cli(*cmd, "--out", str(out)), random.Random(3).uniform(3.0, 20.0))
    if not out.exists():
        assert subprocess.run(_cli(*cmd, "--out", str(out)), capture_output=True).returncode == 0
    from h2r_bench.splits import resolve_split

    assert resolve_split(out).manifest == resolve_split(tmp_path / "ref").manifest | {
        "split": resolve_split(out).manifest["split"]} or _split_summary(out) == _split_summary(tmp_path / "ref")
    assert not _leftovers(tmp_path)


def test_a_killed_writers_temporaries_go_on_the_next_write(tmp_path):
    """What kill -9 leaves beside a split (a hidden .out.tmp-PID folder) is removed by the next write."""
    from h2r_bench.dataset.writer import write_paired_dataset
    from h2r_bench.synthetic import synthetic_clips

    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    stale = tmp_path / f".split.tmp-{dead.pid}"
    (stale / "videos").mkdir(parents=True)
    (stale / "videos" / "file-000.mp4").write_bytes(np.zeros(1000, np.uint8).tobytes())
    write_paired_dataset(tmp_path / "other", synthetic_clips(1), "h2r-bench/other", progress=False)
    assert not stale.exists() and (tmp_path / "other").is_dir()
