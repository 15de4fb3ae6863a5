"""``leaderboard build --human-scores``: SR, preference and embodiment's human component from an expert-study file,
for the verified entries whose prediction files the study rated."""

from __future__ import annotations

import json

import numpy as np
import pytest

from h2r_bench.cli.main import main
from h2r_bench.leaderboard.board import collect
from h2r_bench.leaderboard.verified import make_record, write_record
from h2r_bench.study.scores import FORMAT, FORMAT_VERSION, board_cells


def scores_doc(synth, **methods) -> dict:
    return {"format": FORMAT, "format_version": FORMAT_VERSION, "split": synth.SPLIT,
            "manifest_hash": synth.fake_hash(synth.SPLIT),
            "studies": [{"study": "study-abc", "kind": "success", "raters": ["a", "b", "c"], "num_items": 8},
                        {"study": "study-p", "kind": "preference", "raters": ["a", "b"], "num_items": 4},
                        {"study": "study-e", "kind": "embodiment", "raters": ["a", "b"], "num_items": 4}],
            "methods": methods}


def verify(synth, board, path, sub, tag):
    from h2r_bench.leaderboard.signing import load_private_key

    fields = synth.record_fields(sub, tag)
    write_record(board, path, make_record(path, fields, load_private_key(board.parent / "keys" / "board.pem")))
    return fields["predictions"]


def test_board_takes_sr_preference_and_human_embodiment_from_the_scores_file(board, put, synth, tmp_path):
    copy_sub, first_sub = synth.submission("copy-human", seed=1), synth.submission("first-frame", seed=2, mode="hi2r")
    copy_hashes = verify(synth, board, put(copy_sub, "copy.json"), copy_sub, "1")
    verify(synth, board, put(first_sub, "first.json"), first_sub, "2")
    ids = synth.clip_ids(synth.SPLIT, 4)
    human = {c: 0.25 for c in ids}
    path = tmp_path / "scores.json"
    path.write_text(json.dumps(scores_doc(synth,
        **{"copy-human": {"model": "copy-human", "mode": "h2r", "predictions": copy_hashes,
                          "sr": {"value": 25.0, "ci95": [0.0, 75.0], "n": 4, "study": "study-abc"},
                          "per_clip_success": dict(zip(ids, [1, 0, 0, 0], strict=True)),
                          "preference": {"value": 40.0, "ci95": [20.0, 60.0], "n": 4, "votes": 5, "study": "study-p"},
                          "human_score": human,
                          "human_score_mean": {"value": 0.25, "ci95": [0.25, 0.25], "n": 4, "study": "study-e"}},
           # copy-human's videos rated in the other mode: must not reach the h2r row, nor first-frame's (other videos)
           "ff-h2r": {"model": "first-frame", "mode": "hi2r", "predictions": copy_hashes,
                      "sr": {"value": 100.0, "ci95": [100.0, 100.0], "n": 4, "study": "study-abc"},
                      "per_clip_success": {c: 1 for c in ids}}})))
    plain = {e.method: e for b in collect(board / "submissions", board_dir=board) for e in b.entries}
    scored = {e.method: e for b in collect(board / "submissions", board_dir=board, human_scores=[path]) for e in b.entries}
    assert plain["copy-human"].cells["sr"].value is None
    assert scored["copy-human"].cells["sr"].value == 25.0 and scored["copy-human"].cells["sr"].ci95 == (0.0, 75.0)
    assert scored["copy-human"].cells["preference"].value == 40.0
    assert scored["first-frame"].cells["sr"].value is None
    rows = copy_sub["metrics"]["per_clip"]
    want = np.mean([100 * np.mean([r["arm_similarity"], r["clip_similarity"], r["dreamsim_similarity"], 0.25]) for r in rows])
    assert board_cells([path], copy_sub, copy_hashes)["embodiment"][0] == pytest.approx(want)
    assert scored["copy-human"].cells["embodiment"].value == pytest.approx(want)

    out = tmp_path / "built"
    assert main(["leaderboard", "build", "--board", str(board), "--out", str(out), "--human-scores", str(path)]) == 0
    text = (out / "README.md").read_text()
    assert "Preference" in text and "25.0 [0.0, 75.0]" in text and "40.0 [20.0, 60.0]" in text
