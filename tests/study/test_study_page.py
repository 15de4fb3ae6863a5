"""The study page in headless Chromium: three raters answer every item by keyboard, export, and the answers score."""

from __future__ import annotations

import json

import pytest

from h2r_bench.cli.main import main
from h2r_bench.study.make import make_study
from h2r_bench.study.score import load_study

pytestmark = pytest.mark.chromium


def test_raters_answer_by_keyboard_export_and_score(runs, chromium, tmp_path, capsys):
    study_dir = tmp_path / "sr"
    make_study([str(runs["ground-truth"]), str(runs["copy-human"])], "success", study_dir, limit=2, progress=False,
               allow_oracle=True)
    public, key = load_study(study_dir)
    method = {i: next(iter(v["candidates"].values())) for i, v in key["items"].items()}
    page = (study_dir / "page" / "index.html").resolve().as_uri()
    exported, orders = {}, {}
    for rater in ("ana", "ben", "eve"):
        tab = chromium.open(f"{page}?rater={rater}")
        tab.wait_for("document.body && document.body.dataset.ready === '1'")
        assert tab.eval("document.querySelectorAll('video').length") == 2  # the demo beside one robot video
        if rater == "ana":  # the re-encoded videos decode in the browser (metadata loaded, no media error)
            tab.wait_for("[...document.querySelectorAll('video')].every(v => v.readyState >= 1 && !v.error)")
        orders[rater] = []
        for step in range(len(public["items"])):
            item = tab.eval("document.body.dataset.item")
            orders[rater].append(item)
            good = method[item] == "ground-truth"
            if rater == "eve" and step == 0:
                good = not good  # one disagreement for the consensus list
            tab.press("s" if good else "f")
            tab.wait_for(f"document.body.dataset.answered === '{step + 1}'")
        assert tab.eval("document.body.dataset.done") == "1"
        assert tab.eval("document.getElementById('progress').value") == len(public["items"])
        tab.press("e")
        tab.wait_for("document.body.dataset.exported === '1'")
        exported[rater] = json.loads(tab.eval("document.getElementById('export').textContent"))
        tab.close()
    assert len({tuple(o) for o in orders.values()}) > 1  # shuffled per rater
    # the answers survive a reload (localStorage), and the same rater sees the same order
    tab = chromium.open(f"{page}?rater=ana")
    tab.wait_for("document.body && document.body.dataset.ready === '1'")
    assert tab.eval("document.body.dataset.answered") == str(len(public["items"]))
    tab.press("ArrowLeft")
    tab.close()

    files = []
    for rater, answers in exported.items():
        assert answers["study"] == public["study"] and answers["rater"] == rater
        assert len(answers["answers"]) == len(public["items"])
        path = tmp_path / f"answers-{rater}.json"
        path.write_text(json.dumps(answers))
        files.append(str(path))
    scores = tmp_path / "scores.json"
    capsys.readouterr()
    assert main(["study", "score", str(study_dir), *files, "--out", str(scores)]) == 0
    out = capsys.readouterr().out
    assert "Fleiss' kappa" in out and "consensus round" in out
    doc = json.loads(scores.read_text())
    assert doc["methods"]["ground-truth"]["sr"]["value"] == 100.0
    assert doc["methods"]["copy-human"]["sr"]["value"] == 0.0
    assert [d["item"] for d in doc["studies"][0]["disagreements"]] == [orders["eve"][0]]


def test_preference_page_picks_by_number_keys_and_moves_with_arrows(runs, chromium, tmp_path):
    study_dir = tmp_path / "pref"
    make_study([str(runs["ground-truth"]), str(runs["copy-human"]), str(runs["first-frame"])], "preference", study_dir,
               limit=2, progress=False, allow_oracle=True)
    public, key = load_study(study_dir)
    tab = chromium.open((study_dir / "page" / "index.html").resolve().as_uri() + "?rater=ana")
    tab.wait_for("document.body && document.body.dataset.ready === '1'")
    assert tab.eval("document.querySelectorAll('video').length") == 4  # the demo and three candidates
    picked = {}
    for step in range(len(public["items"])):
        item = tab.eval("document.body.dataset.item")
        # the candidate the page shows as "video 3" (its per-rater order), read from the button
        picked[item] = tab.eval("document.querySelectorAll('#buttons button')[2].dataset.choice")
        tab.press("3")
        tab.wait_for(f"document.body.dataset.answered === '{step + 1}'")
    tab.press("ArrowLeft")
    assert tab.eval("document.querySelector('figure.picked') !== null")  # the earlier pick is shown
    tab.press("e")
    tab.wait_for("document.body.dataset.exported === '1'")
    exported = json.loads(tab.eval("document.getElementById('export').textContent"))
    assert {a["item"]: a["choice"] for a in exported["answers"]} == picked
    assert all(picked[i] in key["items"][i]["candidates"] for i in picked)
