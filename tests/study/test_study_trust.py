"""Study scores are bound to what was rated and to the people who rated it (issue 23)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from h2r_bench.cli.main import main
from h2r_bench.errors import H2RError, ScoreFileError
from h2r_bench.study.answers import AnswersError
from h2r_bench.study.make import make_study
from h2r_bench.study.score import load_study, score_study
from h2r_bench.study.scores import merge_scores, method_scores


def answers(path: Path, study: str, rater, choices: dict) -> Path:
    path.write_text(json.dumps({"study": study, "rater": rater,
                                "answers": [{"item": i, "choice": c} for i, c in choices.items()]}))
    return path


@pytest.fixture(scope="module")
def study(runs, tmp_path_factory):
    out = tmp_path_factory.mktemp("trust") / "sr"
    make_study([str(runs["copy-human"])], "success", out, limit=4, progress=False)
    return out


def test_the_key_and_the_scores_record_each_rated_prediction(study, runs, tmp_path):
    from h2r_bench.predictions import file_sha256

    public, key = load_study(study)
    rated = key["methods"]["copy-human"]["predictions"]
    assert len(rated) == 4 and all(rated[c] == file_sha256(runs["copy-human"] / "predictions" / f"{c}.mp4") for c in rated)
    files = [answers(tmp_path / f"{r}.json", public["study"], r, {it["item"]: "failure" for it in public["items"]})
             for r in ("ana", "ben")]
    scores = tmp_path / "scores.json"
    doc = merge_scores(score_study(study, files), scores)
    assert doc["methods"]["copy-human"]["predictions"] == rated and doc["studies"][0]["study"] == public["study"]
    # eval attaches the scores only to the rated files: the same name on other videos is refused
    split_hash = doc["manifest_hash"]
    assert method_scores(scores, "copy-human", "hi2r", split_hash, pred_dir=runs["copy-human"] / "predictions").sr
    with pytest.raises(ScoreFileError, match="rated other videos"):
        method_scores(scores, "copy-human", "hi2r", split_hash, pred_dir=runs["ground-truth"] / "predictions")


@pytest.mark.parametrize("names", [("ana", "Ana"), ("ana", "ana\u200b"), ("ana", "\u0430na"), ("ana", "ＡＮＡ")])
def test_one_person_under_two_spellings_is_one_rater(study, tmp_path, names):
    public, _ = load_study(study)
    choices = {it["item"]: "success" for it in public["items"]}
    files = [answers(tmp_path / f"{i}.json", public["study"], name, choices) for i, name in enumerate(names)]
    with pytest.raises(AnswersError, match="also answered"):
        score_study(study, files)


@pytest.mark.parametrize("name", ["<b>ana</b>", "ana\x1b[2J", "", "\u200b", ["ana"]])
def test_rater_names_with_html_or_control_characters_are_refused(study, tmp_path, name):
    public, _ = load_study(study)
    path = answers(tmp_path / "a.json", public["study"], name, {it["item"]: "success" for it in public["items"]})
    with pytest.raises(AnswersError, match="rater"):
        score_study(study, [path])


def test_invisible_and_bidi_characters_never_reach_the_scores(study, tmp_path):
    public, _ = load_study(study)
    path = answers(tmp_path / "a.json", public["study"], "\u202eana\u200d", {it["item"]: "success" for it in public["items"]})
    assert score_study(study, [path])["study"]["raters"] == ["ana"]


def test_consensus_settles_only_disagreements_and_is_recorded(study, tmp_path):
    public, key = load_study(study)
    items = [it["item"] for it in public["items"]]
    lone = answers(tmp_path / "eve.json", public["study"], "eve", {i: "failure" for i in items})
    agreed = tmp_path / "agreed.json"
    agreed.write_text(json.dumps({i: "success" for i in items}))  # one rater said failure on all: nothing to settle
    with pytest.raises(H2RError, match="is not a disagreement"):
        score_study(study, [lone], consensus=agreed)
    split = {i: ("success" if n == 0 else "failure") for n, i in enumerate(items)}
    files = [lone, answers(tmp_path / "ana.json", public["study"], "ana", split)]
    agreed.write_text(json.dumps({items[0]: "success"}))
    scored = score_study(study, files, consensus=agreed)
    (override,) = scored["study"]["consensus"]
    assert override["item"] == items[0] and override["consensus"] == "success" and override["majority"] is None
    assert override["votes"] == {"success": 1, "failure": 1}
    assert scored["methods"]["copy-human"]["sr"]["value"] == 25.0


def test_malformed_inputs_to_score_are_one_line(study, runs, tmp_path, capsys):
    public, _ = load_study(study)
    items = [it["item"] for it in public["items"]]
    listed = tmp_path / "listed.json"
    listed.write_text(json.dumps({"study": public["study"], "rater": "ana",
                                  "answers": [{"item": [items[0]], "choice": "success"}]}))
    deep = tmp_path / "deep.json"
    deep.write_text('{"study": "x", "rater": "y", "answers": ' + "[" * 100_000 + "]" * 100_000 + "}")
    good = answers(tmp_path / "good.json", public["study"], "ana", {i: "success" for i in items})
    nested_scores = tmp_path / "scores.json"
    nested_scores.write_text("[" * 100_000 + "]" * 100_000)
    for argv, why in (([str(listed)], "must be strings"), ([str(deep)], "nested"),
                      ([str(good), "--out", str(nested_scores)], "nested")):
        assert main(["study", "score", str(study), *argv]) == 2
        err = capsys.readouterr().err
        assert why in err and "Traceback" not in err and len(err.strip().splitlines()) == 1, err


def test_make_refuses_bad_limits_and_runs_and_leaves_nothing_when_it_fails(runs, tmp_path, monkeypatch, capsys):
    out = tmp_path / "s"
    assert main(["study", "make", "--runs", str(runs["copy-human"]), "--kind", "success", "--out", str(out),
                 "--limit", "-1"]) == 2
    assert "--limit must be an integer >= 1" in capsys.readouterr().err and not out.exists()
    bare = tmp_path / "bare"
    (bare / "predictions").mkdir(parents=True)
    (bare / "run.json").write_text(json.dumps({"model": "x", "mode": "h2r", "split": "sim-h2r/tiny"}))
    assert main(["study", "make", "--runs", str(bare), "--kind", "success", "--out", str(out)]) == 2
    assert "lacks manifest_hash" in capsys.readouterr().err and not out.exists()

    import h2r_bench.study.make as make

    calls = []

    def failing(frames, out_dir):
        calls.append(1)
        if len(calls) == 3:
            raise OSError("disk full")
        return original(frames, out_dir)

    original = make._encode
    monkeypatch.setattr(make, "_encode", failing)
    with pytest.raises(OSError, match="disk full"):
        make_study([str(runs["copy-human"])], "success", out, limit=2, progress=False)
    assert not out.exists() and sorted(p.name for p in tmp_path.iterdir()) == ["bare"]
    monkeypatch.setattr(make, "_encode", original)
    make_study([str(runs["copy-human"])], "success", out, limit=2, progress=False)  # the rerun is not blocked
    assert (out / "key.json").is_file() and len(list((out / "page" / "v").glob("*.mp4"))) == 4


def test_make_refuses_an_oracle_run_unless_allowed(runs, tmp_path, capsys):
    """issue 22: the ground-truth oracle returns the reference; rating it rates the reference, so --allow-oracle."""
    out = tmp_path / "pref"
    argv = ["study", "make", "--runs", str(runs["ground-truth"]), str(runs["copy-human"]), "--kind", "preference",
            "--out", str(out), "--limit", "1"]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert "oracle" in err and "--allow-oracle" in err and len(err.splitlines()) == 1 and not out.exists()
    assert main([*argv, "--allow-oracle"]) == 0 and (out / "key.json").is_file()
