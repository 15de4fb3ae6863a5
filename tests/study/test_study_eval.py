"""A success study's scores reach metrics.json through ``eval --human-scores`` and the submission validates."""

from __future__ import annotations

import json

import pytest

from h2r_bench.cli.main import main
from h2r_bench.errors import SubmissionError
from h2r_bench.evaluate import EvalConfig, evaluate
from h2r_bench.leaderboard import make_submission, write_submission
from h2r_bench.leaderboard.validate import validate_file
from h2r_bench.study.make import make_study
from h2r_bench.splits import resolve_split
from h2r_bench.study.score import load_study


@pytest.mark.slow
def test_eval_reads_sr_and_preference_from_the_scores_file(runs, tmp_path):
    study = tmp_path / "sr"
    make_study([str(runs["ground-truth"]), str(runs["copy-human"])], "success", study, progress=False,
               allow_oracle=True)
    public, key = load_study(study)
    files = []
    for rater in ("ana", "ben", "eve"):
        answers = [{"item": i, "choice": "success" if next(iter(v["candidates"].values())) == "ground-truth" else "failure"}
                   for i, v in key["items"].items()]
        files.append(tmp_path / f"{rater}.json")
        files[-1].write_text(json.dumps({"study": public["study"], "rater": rater, "answers": answers}))
    scores = tmp_path / "scores.json"
    assert main(["study", "score", str(study), *map(str, files), "--out", str(scores)]) == 0
    out = tmp_path / "eval"
    assert main(["eval", "--pred", str(runs["copy-human"] / "predictions"), "--split", "sim-h2r/tiny", "--out", str(out),
                 "--name", "copy-human", "--mode", "hi2r", "--human-scores", str(scores), "--bootstrap", "100"]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["aggregates"]["sr"]["value"] == 0.0 and metrics["aggregates"]["sr"]["n"] == 4
    assert metrics["human_study"]["studies"] == [public["study"]]
    assert "preference" not in metrics["aggregates"]  # no preference study in the file
    # the submission carries the method's slice of the study, and the validator checks the numbers against it
    result = evaluate(runs["copy-human"] / "predictions", resolve_split("sim-h2r/tiny"), mode="hi2r",
                      config=EvalConfig(human_scores=scores, bootstrap_samples=100, progress=False),
                      model_info={"name": "copy-human", "description": "", "weights": None})
    sub = make_submission(result, {"name": "copy-human", "baseline": True})
    assert sub["study"]["scores"]["sr"]["value"] == 0.0
    validate_file(write_submission(sub, tmp_path / "sub.json"))
    sub["metrics"]["aggregates"]["sr"]["value"] = 100.0  # a claim the study does not support
    with pytest.raises(SubmissionError, match="the study says"):
        validate_file(write_submission(sub, tmp_path / "forged.json"))
    # a method the file does not hold is an error naming what it holds
    assert main(["eval", "--pred", str(runs["copy-human"] / "predictions"), "--split", "sim-h2r/tiny",
                 "--out", str(tmp_path / "e2"), "--name", "mitty", "--mode", "hi2r", "--human-scores", str(scores)]) == 2
