"""Argument errors come before any work: exit 2, one line, no traceback, nothing left behind."""

from __future__ import annotations

import os
import stat

import numpy as np
import pytest

from h2r_bench.cli.main import main
from h2r_bench.predictions import write_prediction


def _one_line_error(capsys, *needles: str) -> str:
    captured = capsys.readouterr()
    err = captured.err.strip()
    assert "Traceback" not in captured.err and len(err.splitlines()) == 1, captured.err
    for needle in needles:
        assert needle in err, err
    return err


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--limit", "0"], "--limit"),
        (["--limit", "-1"], "--limit"),
        (["--model-arg", "steps=3"], "takes no --model-arg options"),
        (["--name", "a<b"], "--name"),
        (["--seed", "-1"], "--seed"),
        (["--batch-size", "0"], "--batch-size"),
    ],
)
def test_run_refuses_bad_numbers_before_work(tmp_path, capsys, args, needle):
    out = tmp_path / "run"
    assert main(["run", "--model", "copy-human", "--out", str(out), "--no-progress", *args]) == 2
    _one_line_error(capsys, needle)
    assert not out.exists()  # no run.json that would block the next run


def test_run_refuses_an_out_that_is_a_file(tmp_path, capsys):
    out = tmp_path / "file"
    out.write_text("mine")
    assert main(["run", "--model", "copy-human", "--out", str(out), "--no-progress"]) == 2
    _one_line_error(capsys, str(out), "not a folder")
    assert out.read_text() == "mine"


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes anywhere")
def test_run_refuses_an_unwritable_out(tmp_path, capsys):
    parent = tmp_path / "ro"
    parent.mkdir()
    parent.chmod(stat.S_IRUSR | stat.S_IXUSR)
    try:
        assert main(["run", "--model", "copy-human", "--out", str(parent / "run"), "--no-progress"]) == 2
        _one_line_error(capsys, "not writable")
    finally:
        parent.chmod(0o755)


def test_out_on_a_read_only_place_is_found_before_work(tmp_path, monkeypatch, capsys):
    """A read-only mount answers EROFS to access(W_OK); the check asks the OS, not the mode bits."""
    import h2r_bench.checks as checks

    real = os.access
    monkeypatch.setattr(checks.os, "access", lambda p, m, **k: False if m & os.W_OK else real(p, m, **k))
    assert main(["eval", "--pred", str(tmp_path), "--split", "sim-h2r/tiny", "--out", str(tmp_path / "o")]) == 2
    _one_line_error(capsys, "not writable")


@pytest.mark.parametrize("bootstrap", ["0", "-5", "100001"])
def test_eval_refuses_bad_bootstrap_before_work(tmp_path, capsys, bootstrap):
    assert main(["eval", "--pred", str(tmp_path), "--split", "sim-h2r/tiny", "--bootstrap", bootstrap]) == 2
    _one_line_error(capsys, "--bootstrap")


def test_eval_never_replaces_metrics_without_force(tmp_path, capsys):
    run = tmp_path / "run"
    (run / "predictions").mkdir(parents=True)
    (run / "metrics.json").write_text('{"mine": true}')
    assert main(["eval", "--pred", str(run / "predictions"), "--split", "sim-h2r/tiny"]) == 2
    _one_line_error(capsys, "metrics.json", "--force")
    assert (run / "metrics.json").read_text() == '{"mine": true}'


def test_eval_hint_names_resample_only_when_it_can_help(tmp_path, capsys):
    pred = tmp_path / "pred"
    write_prediction(pred, "sim-h2r-tiny-000000", np.zeros((41, 224, 416, 3), np.uint8))
    for i in (1, 2, 3):
        (pred / f"sim-h2r-tiny-00000{i}.mp4").write_bytes(b"not a video")
    assert main(["eval", "--pred", str(pred), "--split", "sim-h2r/tiny", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "sim-h2r-tiny-000001.mp4" in err and "--resample" not in err


def test_data_info_of_a_missing_folder_says_so(capsys):
    assert main(["data", "info", "/no/such/dir"]) == 2
    err = _one_line_error(capsys, "/no/such/dir")
    assert "unknown split" not in err and "no such folder" in err


def test_leaderboard_build_of_a_missing_folder_is_an_error(tmp_path, capsys):
    assert main(["leaderboard", "build", "--submissions", str(tmp_path / "typo"), "--out", str(tmp_path / "b")]) == 2
    _one_line_error(capsys, "typo", "does not exist")
    assert not (tmp_path / "b").exists()


def test_ctrl_c_prints_one_line_and_exits_130(monkeypatch, capsys):
    import h2r_bench.cli.run as run_verb

    def interrupted(args):
        raise KeyboardInterrupt

    monkeypatch.setattr(run_verb, "run", interrupted)
    assert main(["run", "--model", "copy-human"]) == 130
    assert capsys.readouterr().err.strip() == "h2r-bench run: interrupted; rerun with --resume"
