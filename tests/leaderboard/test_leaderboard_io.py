"""make_submission / write_submission / load_submission, and the manifest registry."""

from __future__ import annotations

import json
import math

import pytest

from h2r_bench.errors import SubmissionError
from h2r_bench.leaderboard import (
    known_manifests, load_submission, make_submission, register_manifest, validate_file, write_submission,
)
from h2r_bench.leaderboard.manifests import manifest_record


def test_make_write_load_round_trip(board, synth):
    metrics = synth.metrics()
    sub = make_submission(metrics, {"name": "My method"})
    assert sub["method"] == {"name": "My method", "description": "", "url": None, "authors": None,
                             "baseline": False, "paper": None, "params": None, "notes": None}
    path = write_submission(sub, board / "submissions" / "nested" / "mine.json")
    assert load_submission(path, board_dir=board) == sub
    assert validate_file(path, board_dir=board) == sub
    assert [p.name for p in path.parent.iterdir()] == ["mine.json"]  # no temporary file left behind


def test_make_submission_rejects_bad_input(synth):
    with pytest.raises(SubmissionError, match="metrics.format"):
        make_submission({"format": "something"}, {"name": "x"})
    with pytest.raises(SubmissionError, match="method.name: missing"):
        make_submission(synth.metrics(), {"description": "no name"})
    with pytest.raises(SubmissionError, match="method.score: unexpected field"):
        make_submission(synth.metrics(), {"name": "x", "score": 1})


def test_write_submission_refuses_nan_and_keeps_the_old_file(tmp_path, synth):
    path = tmp_path / "sub.json"
    good = synth.submission()
    write_submission(good, path)
    bad = synth.submission()
    bad["metrics"]["aggregates"]["psnr"]["value"] = math.nan
    with pytest.raises(SubmissionError, match="null with a reason"):
        write_submission(bad, path)
    assert json.loads(path.read_text()) == good
    assert [p.name for p in tmp_path.iterdir()] == ["sub.json"]


def test_known_manifests_and_register(board, synth):
    known = known_manifests(board)
    entry = known[synth.fake_hash(synth.SPLIT)]
    assert {k: entry[k] for k in ("split", "clip_ids")} == {"split": synth.SPLIT, "clip_ids": synth.clip_ids(synth.SPLIT, 4)}
    assert entry["features"]["clips"] == 4 and entry["features"]["dim"] == 400  # the reference I3D features
    assert (board / "manifests" / "sim-h2r__tiny.json").is_file()
    with pytest.raises(SubmissionError, match="manifest_hash"):
        register_manifest("sim-h2r/test", "sha256:nothex", ["a"], board)
    with pytest.raises(SubmissionError, match="clip_ids: duplicate"):
        register_manifest("sim-h2r/test", synth.fake_hash("t"), ["a", "a"], board)


def test_malformed_manifest_file_is_reported(board):
    (board / "manifests" / "broken.json").write_text('{"split": "x", "manifest_hash": 3}')
    with pytest.raises(SubmissionError) as info:
        known_manifests(board)
    assert "broken.json" in str(info.value) and any(p.startswith("manifest_hash:") for p in info.value.problems)


def test_dataset_manifest_form_is_accepted_and_its_hash_checked():
    from h2r_bench.dataset.layout import manifest_hash

    manifest = {"format": "h2r-bench.manifest", "format_version": 1, "split": "sim-h2r/tiny",
                "clips": [{"clip_id": "a", "episode_index": 0, "videos": {}}], "files": {}}
    manifest["manifest_hash"] = manifest_hash(manifest)
    assert manifest_record(manifest) == {"split": "sim-h2r/tiny", "manifest_hash": manifest["manifest_hash"],
                                         "clip_ids": ["a"]}
    manifest["clips"][0]["clip_id"] = "b"
    with pytest.raises(SubmissionError, match="manifest_hash: recorded"):
        manifest_record(manifest)


def test_execute_verb_rewrites_the_runs_submission_from_its_metrics(tmp_path, synth):
    """`execute` / `run --execute` (h2r_bench.cli.execute.update_submission), not h2r_bench.policy, keep a run's
    submission.json equal to its metrics.json once exec_sr was merged; method and features stand."""
    from h2r_bench.cli.execute import update_submission
    from h2r_bench.results import load_metrics, write_metrics

    metrics = synth.metrics()
    write_metrics(metrics, tmp_path)
    before = make_submission(metrics, {"name": "My method"})
    write_submission(before, tmp_path / "submission.json")
    merged = load_metrics(tmp_path)
    merged["aggregates"]["exec_sr"] = {"value": 50.0, "ci95": [0.0, 100.0], "n": 4}
    write_metrics(merged, tmp_path)
    assert not update_submission(tmp_path, {"merged_into_metrics": False})
    assert "exec_sr" not in json.loads((tmp_path / "submission.json").read_text())["metrics"]["aggregates"]
    assert update_submission(tmp_path, {"merged_into_metrics": True})
    after = json.loads((tmp_path / "submission.json").read_text())
    assert after["metrics"]["aggregates"]["exec_sr"]["value"] == 50.0
    assert after["method"] == before["method"] and after["features"] == before["features"]
    assert not update_submission(tmp_path / "elsewhere", {"merged_into_metrics": True})  # no submission there
