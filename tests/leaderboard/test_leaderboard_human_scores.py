"""``leaderboard build --human-scores``: SR, preference and embodiment's human component from an expert-study file."""

from __future__ import annotations

import json

import numpy as np
import pytest

from h2r_bench.cli.main import main
from h2r_bench.leaderboard.board import collect
from h2r_bench.study.scores import FORMAT, board_cells



def scores_doc(synth, **methods) -> dict:
    return {"format": FORMAT, "format_version": 1, "split": synth.SPLIT, "manifest_hash": synth.fake_hash(synth.SPLIT),
            "studies": [{"study": "study-abc", "kind": "success", "raters": ["a", "b", "c"], "num_items": 8}],
            "methods": methods}


def test_board_takes_sr_preference_and_human_embodiment_from_the_scores_file(board, put, synth, tmp_path):
    put(synth.submission("copy-human", seed=1), "copy.json")
    put(synth.submission("first-frame", seed=2, mode="hi2r"), "first.json")
    human = {c: 0.25 for c in synth.clip_ids(synth.SPLIT, 4)}
    path = tmp_path / "scores.json"
    path.write_text(json.dumps(scores_doc(synth,
        **{"copy-human": {"model": "copy-human", "mode": "h2r",
                          "sr": {"value": 25.0, "ci95": [0.0, 75.0], "n": 4, "study": "study-abc"},
                          "preference": {"value": 40.0, "ci95": [20.0, 60.0], "n": 4, "votes": 5, "study": "study-p"},
                          "human_score": human},
           # same model name, other mode: must not reach copy-human's h2r row
           "ff-h2r": {"model": "first-frame", "mode": "h2r", "sr": {"value": 99.0, "ci95": [98.0, 100.0], "n": 4,
                                                                    "study": "study-abc"}}})))
    plain = {e.method: e for b in collect(board / "submissions", board_dir=board) for e in b.entries}
    scored = {e.method: e for b in collect(board / "submissions", board_dir=board, human_scores=[path]) for e in b.entries}
    assert plain["copy-human"].cells["sr"].value is None
    assert scored["copy-human"].cells["sr"].value == 25.0 and scored["copy-human"].cells["sr"].ci95 == (0.0, 75.0)
    assert scored["copy-human"].cells["preference"].value == 40.0
    assert scored["first-frame"].cells["sr"].value is None
    sub = synth.submission("copy-human", seed=1)
    rows = sub["metrics"]["per_clip"]
    want = np.mean([100 * np.mean([r["clip_similarity"], r["dreamsim_similarity"], 0.25]) for r in rows])
    assert board_cells([path], sub)["embodiment"][0] == pytest.approx(want)
    assert scored["copy-human"].cells["embodiment"].value == pytest.approx(want)

    out = tmp_path / "built"
    assert main(["leaderboard", "build", "--board", str(board), "--out", str(out), "--human-scores", str(path)]) == 0
    text = (out / "README.md").read_text()
    assert "Preference" in text and "25.0 [0.0, 75.0]" in text and "40.0 [20.0, 60.0]" in text
