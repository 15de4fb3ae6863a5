"""Issue 29's last findings: files a user owns or gives. An export's --overwrite deletes nothing it did not write;
every user-given file is read with a size bound; every module:Class failure is one line; the labels estimator's
exec SR never reaches a run's numbers."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest

from h2r_bench.cli.main import main
from h2r_bench.errors import DatasetError, ModelError, ScoreFileError


def test_export_overwrite_refuses_a_folder_holding_the_users_files(tmp_path, capsys):
    """Finding: `data clips --export DIR --overwrite` deleted files the user had added inside an earlier export."""
    out = tmp_path / "inputs"
    assert main(["data", "clips", "sim-h2r/tiny", "--export", str(out)]) == 0
    notes, mine = out / "notes.txt", out / "human" / "my-edit.mp4"
    notes.write_text("mine")
    mine.write_bytes(b"mine too")
    capsys.readouterr()
    assert main(["data", "clips", "sim-h2r/tiny", "--export", str(out), "--overwrite"]) == 2
    err = capsys.readouterr().err
    assert "holds files a clips export did not write" in err and "human/my-edit.mp4" in err and "notes.txt" in err
    assert notes.read_text() == "mine" and mine.read_bytes() == b"mine too"
    notes.unlink()
    mine.unlink()
    assert main(["data", "clips", "sim-h2r/tiny", "--export", str(out), "--overwrite"]) == 0  # only its own files
    assert len(list((out / "human").iterdir())) == 4


def test_export_guard_counts_only_the_listed_files(tmp_path):
    from h2r_bench.dataset.export import EXPORT
    from h2r_bench.dataset.outputs import check_out

    out = tmp_path / "x"
    (out / "human").mkdir(parents=True)
    (out / "human" / "a.mp4").write_bytes(b"")
    listing = {"format": "h2r-bench.inputs", "clips": [{"clip_id": "a", "human": "human/a.mp4"},
                                                       {"clip_id": "../b", "human": "../b.mp4"}]}
    (out / "inputs.json").write_text(json.dumps(listing))
    assert check_out(out, overwrite=True, kind=EXPORT, name="--export") == out
    (out / "sub").mkdir()
    with pytest.raises(DatasetError, match=r"did not write \(sub/\)"):
        check_out(out, overwrite=True, kind=EXPORT, name="--export")


def _sparse(path, size):
    with open(path, "wb") as f:
        f.truncate(size)  # sparse: costs no disk, and must never be read
    return path


def test_an_oversized_calibration_file_is_refused_before_it_is_read(tmp_path):
    """Finding: the calibration file was read whole (a 9 GB file: MemoryError traceback)."""
    from h2r_bench.baselines.masquerade.calibrate import load_calibration

    big = _sparse(tmp_path / "calibration.json", 9 * 2**30)
    with pytest.raises(ModelError, match=r"calibration .*: 9663676416 bytes is over the 4 MiB limit"):
        load_calibration(big)
    load_calibration()  # the shipped one still loads


def test_oversized_score_and_config_files_are_refused_before_they_are_read(tmp_path):
    from h2r_bench.baselines.mitty.config import MittyConfigError, load_train_file
    from h2r_bench.calibration import load_camera
    from h2r_bench.errors import SourceError
    from h2r_bench.metrics.embodiment import load_human_scores

    for suffix in (".json", ".csv"):
        with pytest.raises(ScoreFileError, match="bytes is over the 16 MiB limit"):
            load_human_scores(_sparse(tmp_path / f"scores{suffix}", 9 * 2**30))
    with pytest.raises(MittyConfigError, match="bytes is over the 1 MiB limit"):
        load_train_file(_sparse(tmp_path / "train.json", 9 * 2**30))
    with pytest.raises(SourceError, match="bytes is over the 16 MiB limit"):
        load_camera(_sparse(tmp_path / "cam.json", 9 * 2**30))
    deep = tmp_path / "deep.json"
    deep.write_text("[" * 100_000 + "]" * 100_000)
    with pytest.raises(ScoreFileError, match="nested 100000 levels deep"):
        load_human_scores(deep)
    good = tmp_path / "good.csv"
    good.write_text("clip_id,score\na,0.5\n")
    assert load_human_scores(good) == {"a": 0.5}


@pytest.mark.parametrize("spec, why", [
    ("os:getcwd", "names a builtin_function_or_method, not a class"),
    ("os:abort", "names a builtin_function_or_method, not a class"),  # refused, never called
    ("datetime:datetime", "cannot be constructed without arguments (TypeError"),
    ("collections:OrderedDict", "makes OrderedDict objects, which cannot be called"),
    ("no_such_module_h2r:Stage", "cannot load the hands stage 'no_such_module_h2r:Stage' (ModuleNotFoundError"),
    ("os:NoSuchThing", "(AttributeError"),
    ("mediapipe-ish", "is neither a built-in nor module:Class"),
])
def test_every_module_class_failure_is_one_clear_line(spec, why):
    """Finding: `hands=os:getcwd` ended in a TypeError traceback (and os:abort was imported and called)."""
    from h2r_bench.baselines.masquerade.pipeline import resolve_stage

    with pytest.raises(ModelError) as err:
        resolve_stage("hands", spec)
    assert why in str(err.value) and len(str(err.value).splitlines()) == 1


def test_a_bad_stage_on_the_command_line_is_one_line(tmp_path, capsys):
    assert main(["run", "--model", "masquerade", "--model-arg", "hands=os:getcwd", "--limit", "1", "--no-progress",
                 "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err
    (line,) = [line for line in err.splitlines() if not line.startswith("INFO ")]
    assert "Traceback" not in err and line.startswith("h2r-bench run: error: masquerade: hands='os:getcwd' names")


def test_execute_with_the_labels_estimator_changes_no_run_file(tmp_path, monkeypatch, capsys):
    """Finding: `execute --estimator labels` merged ground-truth exec SR 100 into copy-human's metrics.json and
    submission.json (its videos execute at 0%); validate said ok."""
    from h2r_bench.dataset.layout import HUMAN_KEY
    from h2r_bench.dataset.loader import PairedClipDataset
    from h2r_bench.policy import execute as ex
    from h2r_bench.predictions import write_prediction
    from h2r_bench.results import write_metrics
    from h2r_bench.splits import resolve_split

    local = resolve_split("sim-h2r/tiny")
    run = tmp_path / "run"
    data = PairedClipDataset(local.root)
    for cid in local.clip_ids:
        write_prediction(run / "predictions", cid, data.video(cid, HUMAN_KEY))
    write_metrics({"format": "h2r-bench.metrics", "split": local.name, "per_clip": [{"clip_id": c} for c in local.clip_ids],
                   "aggregates": {}, "bootstrap": {"num_samples": 100, "seed": 0, "level": 0.95}}, run)
    (run / "submission.json").write_text('{"stands": "for the run\'s own entry"}')
    before = {p: p.read_bytes() for p in (run / "metrics.json", run / "submission.json")}

    class Env:
        camera = (np.zeros((41, 4, 4)), 60.0)

        def close(self):
            pass

    from h2r_bench.policy import rollout

    monkeypatch.setattr(rollout, "make_env", lambda split: Env())  # the recorded poses succeed: the controller's ceiling
    monkeypatch.setattr(rollout, "execute_clip", lambda env, est, split, cid, video, cache=None: {
        "clip_id": cid, "task": "t", "success": True, "progress": 100.0, "pose_error_m": 0.0, "lag_p90_m": 0.0,
        "accel_p90_m": 0.0})
    assert main(["execute", "--pred", str(run / "predictions"), "--split", "sim-h2r/tiny", "--estimator", "labels",
                 "--no-progress"]) == 0
    assert "never merged into metrics.json or submission.json" in capsys.readouterr().out
    assert {p: p.read_bytes() for p in before} == before
    assert json.loads((run / "execute-labels.json").read_text())["exec_sr"]["value"] == 100.0
    assert not (run / "execute.json").exists() and os.listdir(run / "predictions")
