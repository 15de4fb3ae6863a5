"""Nothing a user owns is deleted or overwritten silently; what killed processes leave is cleaned up."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from h2r_bench.atomic import FolderLock, clean_stale, write_text_atomic
from h2r_bench.errors import FolderBusyError, H2RError, VideoError
from h2r_bench.predictions import check_predictions, load_prediction, prediction_path, write_prediction
from h2r_bench.runner import RunConfig, run
from h2r_bench.video import write_video

TINY = "sim-h2r/tiny"


def _dead_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def test_atomic_writes_honour_the_umask(tmp_path):
    old = os.umask(0o022)
    try:
        path = write_text_atomic(tmp_path / "shared.json", "{}")
    finally:
        os.umask(old)
    assert path.stat().st_mode & 0o777 == 0o644  # mkstemp alone gives 0600: nobody else could read a split


def test_stale_temporaries_of_dead_processes_are_removed(tmp_path):
    dead = _dead_pid()
    (tmp_path / f".clip.mp4.tmp-{dead}").write_bytes(b"half")
    (tmp_path / f".out.tmp-{dead}").mkdir()
    (tmp_path / f".out.tmp-{dead}" / "big.mp4").write_bytes(b"x" * 1000)
    (tmp_path / f".run.json.tmp-{dead}-ab12cd").write_text("{")
    mine = tmp_path / f".clip.mp4.tmp-{os.getpid()}"
    mine.write_bytes(b"in progress")
    keep = tmp_path / "clip.mp4"
    keep.write_bytes(b"done")
    removed = clean_stale(tmp_path)
    assert len(removed) == 3
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([mine.name, keep.name])


def test_a_lock_names_its_holder(tmp_path):
    holder = subprocess.Popen([sys.executable, "-c", (
        "import sys, time; from h2r_bench.atomic import FolderLock\n"
        f"with FolderLock({str(tmp_path)!r}, 'h2r-bench run --model x'):\n"
        "    print('held', flush=True); time.sleep(30)")], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        with pytest.raises(FolderBusyError, match=rf"in use by h2r-bench run --model x \(pid {holder.pid} on"):
            with FolderLock(tmp_path, "second"):
                pass
    finally:
        holder.kill()
        holder.wait()
    with FolderLock(tmp_path, "after the holder died"):  # the kernel dropped the dead holder's lock
        pass


def test_run_refuses_predictions_it_did_not_make(tmp_path):
    out = tmp_path / "run"
    write_prediction(out / "predictions", "sim-h2r-tiny-000000", np.zeros((41, 224, 416, 3), np.uint8))
    with pytest.raises(H2RError, match="not made by a run of h2r-bench"):
        run(RunConfig(model="copy-human", split=TINY, out=out, limit=2, progress=False))
    assert not (out / "run.json").exists()


def test_a_truncated_prediction_is_not_finished(tmp_path):
    from h2r_bench.predictions import check_finished

    video = np.zeros((41, 224, 416, 3), np.uint8)
    for clip_id in ("a", "b", "c"):
        write_prediction(tmp_path, clip_id, video)
    path = prediction_path(tmp_path, "b")
    path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    write_video(tmp_path / "c.mp4", video[:20], fps=8)  # decodes, but not to the protocol
    problems = check_finished(tmp_path, ["a", "b", "c"])
    assert sorted(problems) == ["b", "c"] and "(20, 224, 416, 3)" in problems["c"]


@pytest.mark.slow
def test_resume_regenerates_a_truncated_prediction(tmp_path, caplog):
    out = tmp_path / "run"
    first = run(RunConfig(model="copy-human", split=TINY, out=out, limit=2, progress=False))
    path = prediction_path(out / "predictions", "sim-h2r-tiny-000001")
    path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])  # what a crashed disk or a bad copy leaves
    (out / "metrics.json").unlink()
    again = run(RunConfig(model="copy-human", split=TINY, out=out, limit=2, resume=True, progress=False))
    assert "sim-h2r-tiny-000001.mp4" in caplog.text and "generating it again" in caplog.text
    assert again["per_clip"] == first["per_clip"]


def test_resample_goes_by_timestamps(tmp_path):
    frames = np.zeros((41, 224, 416, 3), np.uint8)
    write_video(tmp_path / "a.mp4", frames, fps=30)  # 41 frames, but 1.3 s of video
    with pytest.raises(Exception, match=r"lasts 1\.33 s .* a clip needs 5\.00 s"):
        check_predictions(tmp_path, ["a"], resample=True)
    with pytest.raises(VideoError, match="resample"):
        load_prediction(tmp_path, "a", resample=False)


def test_build_sim_overwrite_never_replaces_a_folder_that_is_not_a_split(tmp_path, capsys):
    from h2r_bench.cli.main import main

    mine = tmp_path / "photos"
    mine.mkdir()
    (mine / "holiday.jpg").write_bytes(b"precious")
    assert main(["data", "build-sim", "--split", "sim-h2r/tiny", "--num-clips", "1", "--out", str(mine),
                 "--overwrite"]) == 2
    assert "not an h2r-bench split" in capsys.readouterr().err
    assert (mine / "holiday.jpg").read_bytes() == b"precious"


def test_convert_overwrite_never_replaces_its_own_input(tmp_path, capsys):
    from h2r_bench.cli.main import main

    src = tmp_path / "s"
    for sub in ("human", "robot"):
        write_video(src / sub / "a.mp4", np.zeros((50, 224, 416, 3), np.uint8), fps=8)
    assert main(["data", "convert", "folders", "--human", str(src / "human"), "--robot", str(src / "robot"),
                 "--out", str(src), "--overwrite"]) == 2
    assert "holds an input" in capsys.readouterr().err
    assert (src / "human" / "a.mp4").is_file()


def test_metrics_json_is_written_with_a_name_readable_by_others(tmp_path):
    old = os.umask(0o002)
    try:
        write_text_atomic(tmp_path / "x.json", json.dumps({}))
    finally:
        os.umask(old)
    assert Path(tmp_path / "x.json").stat().st_mode & 0o777 == 0o664
