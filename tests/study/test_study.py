"""study make (anonymity, layout), study score (SR, preference, agreement vs statsmodels), bad answer files."""

from __future__ import annotations

import json
from pathlib import Path

import av
import numpy as np
import pytest

from h2r_bench.cli.main import main
from h2r_bench.errors import H2RError, ScoreFileError
from h2r_bench.study.agreement import fleiss_kappa, randolph_kappa, raw_agreement
from h2r_bench.study.answers import AnswersError
from h2r_bench.study.make import make_study
from h2r_bench.study.score import load_study, score_study
from h2r_bench.study.scores import merge_scores, method_scores


def write_answers(path: Path, study_id: str, rater: str, answers: dict[str, str]) -> Path:
    path.write_text(json.dumps({"study": study_id, "rater": rater,
                                "answers": [{"item": i, "choice": c} for i, c in answers.items()]}))
    return path


@pytest.fixture(scope="module")
def success_study(runs, tmp_path_factory):
    out = tmp_path_factory.mktemp("study") / "sr"
    make_study([str(runs["ground-truth"]), str(runs["copy-human"])], "success", out, limit=3, progress=False,
               allow_oracle=True)
    return out


def truthful(public, key, flip: set[str] = frozenset()) -> dict[str, str]:
    """success for ground-truth, failure for copy-human; items in ``flip`` answered the other way."""
    out = {}
    for item in public["items"]:
        method = next(iter(key["items"][item["item"]]["candidates"].values()))
        good = (method == "ground-truth") != (item["item"] in flip)
        out[item["item"]] = "success" if good else "failure"
    return out


def test_page_reveals_no_method(success_study, runs):
    page = success_study / "page"
    public, key = load_study(success_study)
    assert len(public["items"]) == 6 and {m for m in key["methods"]} == {"ground-truth", "copy-human"}
    secrets = ["ground-truth", "copy-human", "ground", "copy", "human", "oracle", str(runs["copy-human"])]
    files = sorted(p for p in page.rglob("*") if p.is_file())
    assert {p.suffix for p in files} == {".html", ".json", ".mp4"}
    videos = [p for p in files if p.suffix == ".mp4"]
    assert len(videos) == 3 + 6  # one demo per clip, one per candidate
    for path in files:
        assert not any(s in path.name for s in secrets)
        if path.suffix == ".mp4":
            data = path.read_bytes()
            assert not any(s.encode() in data for s in secrets), path
            with av.open(str(path)) as c:
                tags = {**c.metadata, **c.streams.video[0].metadata}
            assert set(tags) <= {"encoder", "major_brand", "minor_version", "compatible_brands", "handler_name",
                                 "vendor_id", "language"}, tags
            assert not any(s in str(v) for v in tags.values() for s in secrets)
    text = (page / "study.json").read_text() + (page / "index.html").read_text()
    assert not any(s in text for s in ("ground-truth", "copy-human", "clip_id", "sim-h2r-tiny"))
    # no two candidate videos share bytes with a run's prediction file
    preds = {p.read_bytes() for r in runs.values() for p in (r / "predictions").glob("*.mp4")}
    assert not preds & {p.read_bytes() for p in videos}


def test_success_scores_majority_agreement_and_disagreements(success_study, tmp_path):
    public, key = load_study(success_study)
    sid = public["study"]
    items = [it["item"] for it in public["items"]]
    files = [write_answers(tmp_path / "a.json", sid, "ana", truthful(public, key)),
             write_answers(tmp_path / "b.json", sid, "ben", truthful(public, key)),
             write_answers(tmp_path / "e.json", sid, "eve", truthful(public, key, flip={items[0]}))]
    scored = score_study(success_study, files)
    sr = {m: v["sr"]["value"] for m, v in scored["methods"].items()}
    assert sr == {"ground-truth": 100.0, "copy-human": 0.0}  # eve is outvoted
    assert [d["item"] for d in scored["study"]["disagreements"]] == [items[0]]
    ag = scored["study"]["agreement"]
    assert ag["raw_agreement"] == pytest.approx((5 + 1 / 3) / 6) and ag["unanimous"] == pytest.approx(5 / 6)

    from statsmodels.stats.inter_rater import aggregate_raters, fleiss_kappa as sm_fleiss

    table = np.array([[ans[i] for ans in (truthful(public, key), truthful(public, key),
                                          truthful(public, key, flip={items[0]}))] for i in items])
    counts, _ = aggregate_raters(table)
    assert ag["fleiss_kappa"] == pytest.approx(sm_fleiss(counts, method="fleiss"))
    assert ag["randolph_kappa"] == pytest.approx(sm_fleiss(counts, method="randolph"))


@pytest.mark.parametrize("seed", range(5))
def test_kappas_match_statsmodels_on_random_tables(seed):
    from statsmodels.stats.inter_rater import fleiss_kappa as sm_fleiss

    rng = np.random.default_rng(seed)
    raters, k = int(rng.integers(2, 6)), int(rng.integers(2, 5))
    counts = np.stack([rng.multinomial(raters, rng.dirichlet(np.ones(k))) for _ in range(int(rng.integers(5, 40)))])
    assert fleiss_kappa(counts) == pytest.approx(sm_fleiss(counts, method="fleiss"))
    assert randolph_kappa(counts) == pytest.approx(sm_fleiss(counts, method="randolph"))
    assert 0.0 <= raw_agreement(counts) <= 1.0


def test_perfect_agreement_in_one_category_has_no_fleiss_kappa():
    assert fleiss_kappa(np.array([[3, 0], [3, 0]])) is None and randolph_kappa(np.array([[3, 0], [3, 0]])) == 1.0


def test_bad_answer_files_are_refused_with_the_reason(success_study, tmp_path):
    public, key = load_study(success_study)
    sid, good = public["study"], truthful(public, key)
    ok = write_answers(tmp_path / "ok.json", sid, "ana", good)
    cases = {
        "wrong study": (write_answers(tmp_path / "w.json", "study-000000000000", "ben", good), "answers for study"),
        "unknown item": (write_answers(tmp_path / "u.json", sid, "ben", {**good, "item-9999": "success"}), "unknown item"),
        "bad choice": (write_answers(tmp_path / "c.json", sid, "ben", {**good, next(iter(good)): "maybe"}), "none of"),
        "incomplete": (write_answers(tmp_path / "i.json", sid, "ben", dict(list(good.items())[:2])), "answered 2 of 6"),
        "malformed": (tmp_path / "m.json", "not valid JSON"),
        "duplicate key": (tmp_path / "d.json", "duplicate key"),
        "NaN": (tmp_path / "n.json", "not a finite number"),
        "duplicate rater": (write_answers(tmp_path / "r.json", sid, "ana", good), "also answered"),
    }
    (tmp_path / "m.json").write_text('{"study": "x", "rater": ')
    (tmp_path / "d.json").write_text(f'{{"study": "{sid}", "study": "{sid}", "rater": "z", "answers": []}}')
    (tmp_path / "n.json").write_text(f'{{"study": "{sid}", "rater": "z", "answers": [NaN]}}')
    for what, (path, reason) in cases.items():
        with pytest.raises(AnswersError, match=reason) as err:
            score_study(success_study, [ok, path])
        assert str(path) in str(err.value), what
    twice = json.loads(ok.read_text())
    twice["answers"].append(twice["answers"][0])
    (tmp_path / "t.json").write_text(json.dumps(twice))
    with pytest.raises(AnswersError, match="answered twice"):
        score_study(success_study, [tmp_path / "t.json"])
    assert score_study(success_study, [ok, cases["incomplete"][0]], allow_incomplete=True)["study"]["raters"] == ["ana", "ben"]


def test_ties_need_a_consensus_file(success_study, tmp_path):
    public, key = load_study(success_study)
    sid, items = public["study"], [it["item"] for it in public["items"]]
    files = [write_answers(tmp_path / "a.json", sid, "ana", truthful(public, key)),
             write_answers(tmp_path / "b.json", sid, "ben", truthful(public, key, flip={items[1]}))]
    with pytest.raises(H2RError, match="tied"):
        score_study(success_study, files)
    agreed = tmp_path / "agreed.json"
    agreed.write_text(json.dumps({items[1]: truthful(public, key)[items[1]]}))
    scored = score_study(success_study, files, consensus=agreed)
    assert {m: v["sr"]["value"] for m, v in scored["methods"].items()} == {"ground-truth": 100.0, "copy-human": 0.0}
    assert scored["study"]["disagreements"][0]["consensus"] == truthful(public, key)[items[1]]


def test_preference_and_embodiment_merge_into_one_scores_file(runs, tmp_path):
    pref = tmp_path / "pref"
    make_study([str(runs["ground-truth"]), str(runs["copy-human"]), str(runs["first-frame"])], "preference", pref,
               limit=4, progress=False, allow_oracle=True)
    public, key = load_study(pref)
    assert all(len(it["candidates"]) == 3 for it in public["items"])
    by_method = {it["item"]: {m: c for c, m in key["items"][it["item"]]["candidates"].items()} for it in public["items"]}
    items = list(by_method)
    # ana and ben always pick ground-truth; eve picks first-frame on the first item
    files = [write_answers(tmp_path / f"{r}.json", public["study"], r,
                           {i: by_method[i]["first-frame" if (r == "eve" and i == items[0]) else "ground-truth"]
                            for i in items}) for r in ("ana", "ben", "eve")]
    scored = score_study(pref, files)
    share = {m: v["preference"]["value"] for m, v in scored["methods"].items()}
    assert share == pytest.approx({"ground-truth": 100 * 11 / 12, "copy-human": 0.0, "first-frame": 100 / 12})
    lo, hi = scored["methods"]["ground-truth"]["preference"]["ci95"]
    assert lo <= share["ground-truth"] <= hi
    assert scored["study"]["agreement"]["categories"] == 3

    emb = tmp_path / "emb"
    make_study([str(runs["ground-truth"])], "embodiment", emb, limit=2, progress=False, allow_oracle=True)
    epub, ekey = load_study(emb)
    assert all("reference" in it for it in epub["items"])
    efiles = [write_answers(tmp_path / f"e{r}.json", epub["study"], r,
                            {it["item"]: "match" if r != "eve" else "mismatch" for it in epub["items"]})
              for r in ("ana", "ben", "eve")]
    scores = tmp_path / "scores.json"
    merge_scores(scored, scores)
    assert main(["study", "score", str(emb), *map(str, efiles), "--out", str(scores)]) == 0
    doc = json.loads(scores.read_text())
    assert len(doc["studies"]) == 2
    gt = method_scores(scores, "ground-truth", "hi2r", doc["manifest_hash"],
                       clip_ids=[v["clip_id"] for v in ekey["items"].values()])
    assert gt.preference["value"] == pytest.approx(100 * 11 / 12) and gt.sr is None
    assert list(gt.human_score.values()) == pytest.approx([2 / 3, 2 / 3])
    with pytest.raises(ScoreFileError, match="no method 'mitty'"):
        method_scores(scores, "mitty", "hi2r", doc["manifest_hash"])
    with pytest.raises(ScoreFileError, match="the predictions are evaluated on"):
        method_scores(scores, "ground-truth", "hi2r", "sha256:" + "0" * 64)


def test_make_refuses_mixed_splits_duplicate_labels_and_an_existing_folder(runs, tmp_path, success_study):
    with pytest.raises(H2RError, match="LABEL=RUN"):
        make_study([str(runs["copy-human"]), str(runs["copy-human"])], "success", tmp_path / "x", progress=False)
    with pytest.raises(H2RError, match="already there"):
        make_study([str(runs["copy-human"])], "success", success_study, progress=False)
    with pytest.raises(H2RError, match="run.json"):
        make_study([str(tmp_path)], "success", tmp_path / "y", progress=False)
    with pytest.raises(H2RError, match="at least two runs"):
        make_study([str(runs["copy-human"])], "preference", tmp_path / "z", progress=False)
