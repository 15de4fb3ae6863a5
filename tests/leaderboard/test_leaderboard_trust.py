"""Numbers nobody earned stay off the board (issue 23): the verified tier is the board's record, study scores
bind to the rated videos, and a malformed scores file is one clear line."""

from __future__ import annotations

import copy
import json

import pytest

from h2r_bench.cli.main import main
from h2r_bench.errors import H2RError, ScoreFileError
from h2r_bench.leaderboard.board import collect
from h2r_bench.leaderboard.validate import numbers_digest, validate_entry
from h2r_bench.study.scores import FORMAT, load_scores

FORMAT_VERSION = 2  # of the scores file: the rated videos' sha256 (h2r_bench.study.scores)


def hashes(ids, tag="a"):
    return {c: "sha256:" + (tag * 64)[:64] for c in ids}


def entries(board, scores=None):
    return {e.source: e for b in collect(board / "submissions", board_dir=board, human_scores=scores) for e in b.entries}


def record_for(synth, sub, ids, tag="a", executed=False):
    return synth.record_fields(sub, tag, executed, predictions=hashes(ids, tag))


def test_a_hand_written_verification_block_gives_no_tier(board, put, synth, capsys):
    sub = synth.submission("m", seed=1, baseline=False, exec_sr=[100.0] * 4)
    sub["verification"] = {"tool": "h2r-bench leaderboard verify", "h2r_bench": "0.1.0",
                           "verified_utc": "2026-12-16T00:00:00Z",
                           "predictions": {r["clip_id"]: "sha256:" + "0" * 64 for r in sub["metrics"]["per_clip"]},
                           "numbers_sha256": numbers_digest(sub), "mode": {"claimed": "h2r", "evidence": []}}
    path = put(sub, "m.json")
    assert validate_entry(path, board_dir=board)[1].tier == "self-reported"
    assert main(["leaderboard", "validate", "--board", str(board), str(path)]) == 0
    assert "self-reported" in capsys.readouterr().out
    (e,) = entries(board).values()
    assert e.tier == "self-reported" and "verified" not in e.tags


def test_verified_only_with_a_matching_record_on_the_boards_side(board, put, synth, sign):
    sub = synth.submission("m", seed=1, baseline=False, exec_sr=[100.0, 0.0, 100.0, 0.0])
    ids = [r["clip_id"] for r in sub["metrics"]["per_clip"]]
    path = put(sub, "m.json")
    sign(path, record_for(synth, sub, ids))
    (e,) = entries(board).values()
    assert e.tier == "verified" and "exec SR self-reported" in e.tags  # not executed by verify
    sign(path, record_for(synth, sub, ids, executed=True))
    (e,) = entries(board).values()
    assert e.tags[-1] == "verified"
    edited = copy.deepcopy(sub)
    edited["method"]["name"] = "renamed"  # any change after verify: the record no longer matches
    put(edited, "m.json")
    assert validate_entry(path, board_dir=board)[1].tier == "self-reported"
    record = record_for(synth, sub, ids[:3])  # a record that does not list every clip's prediction
    sign(put(sub, "m.json"), record)
    assert validate_entry(path, board_dir=board)[1].tier == "self-reported"


def scores_doc(synth, rated, **method):
    ids = synth.clip_ids(synth.SPLIT, 4)
    entry = {"model": "copy-human", "mode": "h2r", "predictions": rated,
             "sr": {"value": 50.0, "ci95": [0.0, 100.0], "n": 4, "study": "study-sr"},
             "per_clip_success": dict(zip(ids, [1, 0, 1, 0], strict=True)),
             "preference": {"value": 40.0, "ci95": [20.0, 60.0], "n": 4, "votes": 5, "study": "study-pref"}}
    entry.update(method)
    return {"format": FORMAT, "format_version": FORMAT_VERSION, "split": synth.SPLIT,
            "manifest_hash": synth.fake_hash(synth.SPLIT),
            "studies": [{"study": "study-sr", "kind": "success", "raters": ["ana", "ben", "eve"], "num_items": 8},
                        {"study": "study-pref", "kind": "preference", "raters": ["ana", "ben"], "num_items": 4}],
            "methods": {"copy-human": entry}}


def test_study_scores_reach_only_the_verified_entry_whose_videos_were_rated(board, put, synth, tmp_path, sign):
    ids = synth.clip_ids(synth.SPLIT, 4)
    sub = synth.submission("copy-human", seed=1)
    sign(put(sub, "copy.json"), record_for(synth, sub, ids, "a"))
    renamed = copy.deepcopy(sub)  # the same numbers under another name: self-reported, no record
    renamed["method"]["name"] = renamed["metrics"]["model"]["name"] = "ground-truth"
    put(renamed, "renamed.json")
    other = synth.submission("copy-human-2", seed=2)  # verified, but other videos than the study rated
    sign(put(other, "other.json"), record_for(synth, other, ids, "b"))
    scores = tmp_path / "scores.json"
    scores.write_text(json.dumps(scores_doc(synth, hashes(ids, "a"))))
    got = entries(board, [scores])
    assert got["copy.json"].cells["sr"].value == 50.0 and got["copy.json"].cells["preference"].value == 40.0
    assert got["renamed.json"].cells["sr"].value is None and "not verified" in got["renamed.json"].cells["sr"].reason
    assert got["other.json"].cells["sr"].value is None and "no expert study" in got["other.json"].cells["sr"].reason
    # a submission's own SR claim, with a self-consistent study attached, never reaches the board
    claimed = synth.submission("claims", seed=3)
    claimed["metrics"]["aggregates"]["sr"] = {"value": 100.0, "ci95": [100.0, 100.0], "n": 4}
    claimed["study"] = {"format": FORMAT, "format_version": FORMAT_VERSION, "manifest_hash": synth.fake_hash(synth.SPLIT),
                        "model": "copy-human", "mode": "h2r", "scores": {"sr": {"value": 100.0, "ci95": [100.0, 100.0]}}}
    sign(put(claimed, "claims.json"), record_for(synth, claimed, ids, "c"))
    got = entries(board, [scores])
    assert got["claims.json"].tier == "verified" and got["claims.json"].cells["sr"].value is None


@pytest.mark.parametrize("change, why", [
    ({"sr": {"value": 100.0, "ci95": [100.0, 100.0], "n": 4, "study": "study-sr"}}, "mean of per_clip_success is 50"),
    ({"sr": {"value": 50.0, "ci95": [0.0, 100.0], "n": 999, "study": "study-sr"}}, "n: 999, but 4 clips were rated"),
    ({"sr": {"value": 1e9, "ci95": [0.0, 1e9], "n": 4, "study": "study-sr"}}, r"not a number in \[0, 100\]"),
    ({"sr": {"value": -50.0, "ci95": [-60.0, 0.0], "n": 4, "study": "study-sr"}}, r"not a number in \[0, 100\]"),
    ({"sr": {"value": 50.0, "ci95": ["0", "100"], "n": 4, "study": "study-sr"}}, "is not two numbers"),
    ({"sr": {"value": 50.0, "ci95": [60.0, 100.0], "n": 4, "study": "study-sr"}}, "does not bracket"),
    ({"preference": {"value": 40.0, "ci95": [20.0, 60.0], "n": 4, "votes": 5, "study": "study-none"}},
     "no preference study of this file"),
    ({"predictions": {}}, "records the rated videos"),
])
def test_a_scores_file_that_does_not_check_out_is_one_clear_error(board, put, synth, tmp_path, capsys, change, why,
                                                                  sign):
    ids = synth.clip_ids(synth.SPLIT, 4)
    sub = synth.submission("copy-human", seed=1)
    sign(put(sub, "copy.json"), record_for(synth, sub, ids))
    scores = tmp_path / "scores.json"
    scores.write_text(json.dumps(scores_doc(synth, hashes(ids), **change)))
    with pytest.raises(H2RError, match=why):
        entries(board, [scores])
    assert main(["leaderboard", "build", "--board", str(board), "--out", str(tmp_path / "b"),
                 "--human-scores", str(scores)]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1 and str(scores) in err


def test_malformed_scores_files_are_refused_in_one_line(synth, tmp_path):
    deep = tmp_path / "deep.json"
    deep.write_text("[" * 100_000 + "]" * 100_000)
    no_hash = tmp_path / "no-hash.json"
    doc = scores_doc(synth, hashes(synth.clip_ids(synth.SPLIT, 4)))
    doc.pop("manifest_hash")
    no_hash.write_text(json.dumps(doc))
    v1 = tmp_path / "v1.json"
    v1.write_text(json.dumps({**doc, "format_version": 1}))
    for path, why in ((deep, "nested 100000 levels deep"), (no_hash, "manifest_hash: missing"),
                      (v1, "v1 files record no rated videos")):
        with pytest.raises(ScoreFileError, match=why):
            load_scores(path)
