"""Tampered and malformed submissions are rejected, each with a message naming the field."""

from __future__ import annotations

import copy
import json

import pytest

from h2r_bench.errors import SubmissionError
from h2r_bench.leaderboard import validate_file


def _set(sub, dotted, value):
    node = sub
    *parents, last = dotted
    for key in parents:
        node = node[key]
    node[last] = value


def _recompute(sub, synth):
    """Make aggregates consistent with the rows again (a careful tamperer)."""
    from h2r_bench.metrics.bootstrap import bootstrap_ci
    import numpy as np

    m = sub["metrics"]
    m["num_clips"] = len(m["per_clip"])
    for name in ("psnr", "ssim", "mse", "embodiment"):
        v = np.array([r[name] for r in m["per_clip"]])
        b = m["bootstrap"]
        m["aggregates"][name].update(value=float(v.mean()), n=len(v),
                                     ci95=list(bootstrap_ci(v, num_samples=b["num_samples"], seed=b["seed"],
                                                            level=b["level"])))
    m["aggregates"]["fvd"]["n"] = len(m["per_clip"])


def t_value(sub, s):
    sub["metrics"]["aggregates"]["psnr"]["value"] += 0.5


def t_ci(sub, s):
    sub["metrics"]["aggregates"]["ssim"]["ci95"][0] -= 0.01


def t_n(sub, s):
    sub["metrics"]["aggregates"]["mse"]["n"] = 3


def t_row_removed(sub, s):
    del sub["metrics"]["per_clip"][1]


def t_row_removed_consistently(sub, s):
    del sub["metrics"]["per_clip"][1]
    _recompute(sub, s)


def t_row_value_changed(sub, s):
    sub["metrics"]["per_clip"][2]["psnr"] += 3.0


def t_clip_replaced(sub, s):
    sub["metrics"]["per_clip"][0]["clip_id"] = "sim-h2r-tiny-999999"


def t_duplicate_clip(sub, s):
    sub["metrics"]["per_clip"][3]["clip_id"] = sub["metrics"]["per_clip"][0]["clip_id"]


def t_unknown_hash(sub, s):
    sub["metrics"]["manifest_hash"] = s.fake_hash("something else")


def t_split_mismatch(sub, s):
    sub["metrics"]["split"] = "sim-epic/tiny"


def t_other_splits_hash(sub, s):
    sub["metrics"]["manifest_hash"] = s.fake_hash("sim-epic/tiny")


def t_string_number(sub, s):
    sub["metrics"]["per_clip"][0]["ssim"] = "0.6"


def t_bool_number(sub, s):
    sub["metrics"]["aggregates"]["psnr"]["value"] = True


def t_missing_field(sub, s):
    del sub["metrics"]["bootstrap"]


def t_missing_method_name(sub, s):
    del sub["method"]["name"]


def t_extra_top(sub, s):
    sub["extra"] = 1


def t_extra_row_field(sub, s):
    sub["metrics"]["per_clip"][0]["lpips"] = 0.1


def t_wrong_format(sub, s):
    sub["format"] = "h2r-bench.metrics"


def t_wrong_version(sub, s):
    sub["metrics"]["format_version"] = 1


def t_negative_mse(sub, s):
    sub["metrics"]["per_clip"][2]["mse"] = -0.01


def t_ssim_above_one(sub, s):
    sub["metrics"]["per_clip"][0]["ssim"] = 1.2


def t_num_clips(sub, s):
    sub["metrics"]["num_clips"] = 5


def t_fvd_not_bracketed(sub, s):
    sub["metrics"]["aggregates"]["fvd"]["ci95"] = [100.0, 200.0]


def t_fvd_n(sub, s):
    sub["metrics"]["aggregates"]["fvd"]["n"] = 2


def t_null_without_reason(sub, s):
    sub["metrics"]["aggregates"]["fvd"] = {"value": None}


def t_null_hides_metric(sub, s):
    sub["metrics"]["aggregates"]["mse"] = {"value": None, "reason": "did not like it"}


def t_zero_for_missing(sub, s):
    for row in sub["metrics"]["per_clip"]:
        del row["ssim"]


def t_metric_partly_missing(sub, s):
    del sub["metrics"]["per_clip"][1]["psnr"]


def t_protocol(sub, s):
    sub["metrics"]["protocol"]["fps"] = 30


def t_mode(sub, s):
    sub["metrics"]["mode"] = "i2v"


def t_bad_url(sub, s):
    sub["method"]["url"] = "javascript:alert(1)"


def t_bad_hash_format(sub, s):
    sub["metrics"]["manifest_hash"] = "md5:abc"


def t_psnr_over_cap(sub, s):
    sub["metrics"]["psnr_cap_db"] = 10.0


def t_embodiment_row(sub, s):
    sub["metrics"]["per_clip"][1]["embodiment"] = 99.0


def t_ci_reversed(sub, s):
    lo, hi = sub["metrics"]["aggregates"]["fvd"]["ci95"]
    sub["metrics"]["aggregates"]["fvd"]["ci95"] = [hi, lo]


def t_bootstrap_seed(sub, s):
    sub["metrics"]["bootstrap"]["seed"] = 7


def t_fvd_report(sub, s):
    sub["metrics"]["aggregates"]["fvd"]["value"] = 10.0
    sub["metrics"]["aggregates"]["fvd"]["ci95"] = [5.0, 15.0]


def t_submission_v1(sub, s):
    sub["format_version"] = 1
    del sub["features"]


def t_fvd_zero(sub, s):  # FVD 0 would rank first; the features say otherwise
    sub["metrics"]["aggregates"]["fvd"].update(value=0.0, ci95=[0.0, 0.0])
    sub["metrics"]["fvd"].update(value=0.0, ci_low=0.0, ci_high=0.0)


def t_fvd_interval(sub, s):
    lo, hi = sub["metrics"]["aggregates"]["fvd"]["ci95"]
    sub["metrics"]["aggregates"]["fvd"]["ci95"] = [lo - 50.0, hi + 50.0]
    sub["metrics"]["fvd"].update(ci_low=lo - 50.0, ci_high=hi + 50.0)


def t_features_missing(sub, s):
    del sub["features"]


def t_sr_claim(sub, s):
    sub["metrics"]["aggregates"]["sr"] = {"value": 100.0, "ci95": [100.0, 100.0], "n": 4}


def t_study_unchecked(sub, s):
    t_sr_claim(sub, s)
    sub["study"] = {"format": "h2r-bench.study-scores", "format_version": 1}


def t_study_forged(sub, s):
    """A well-formed study slice that does not support the claimed SR."""
    t_sr_claim(sub, s)
    m = sub["metrics"]
    sub["study"] = {"format": "h2r-bench.human-scores", "format_version": 2, "manifest_hash": m["manifest_hash"],
                    "model": m["model"]["name"], "mode": m["mode"], "studies": ["study-x"],
                    "scores": {"sr": {"value": 0.0, "ci95": [0.0, 0.0], "n": 4, "study": "study-x"}}}


def t_num_clips_float(sub, s):
    sub["metrics"]["num_clips"] = 4.0


def t_bidi_name(sub, s):
    sub["method"]["name"] = "good\u202eevil"


def t_long_text(sub, s):
    sub["metrics"]["model"]["config"] = {"notes": "x" * 5000}


def t_big_bootstrap(sub, s):
    sub["metrics"]["bootstrap"]["num_samples"] = 100_000


def t_run_record(sub, s):
    sub["metrics"]["run"]["split"] = "sim-h2r/test"


def t_row_ci_null(sub, s):
    sub["metrics"]["aggregates"]["psnr"]["ci95"] = None


def t_top_array(sub, s):
    return [sub]


TAMPERINGS = [
    (t_value, "metrics.aggregates.psnr.value: ", "does not match the mean of per_clip psnr"),
    (t_ci, "metrics.aggregates.ssim.ci95: ", "bootstrap interval"),
    (t_n, "metrics.aggregates.mse.n: 3", "rows"),
    (t_row_removed, "metrics.per_clip: 1 clip ids of split sim-h2r/tiny missing", "sim-h2r-tiny-000001"),
    (t_row_removed_consistently, "metrics.per_clip: 1 clip ids of split sim-h2r/tiny missing", "000001"),
    (t_row_value_changed, "metrics.aggregates.psnr.value: ", "does not match the mean"),
    (t_clip_replaced, "metrics.per_clip: 1 clip ids not in split sim-h2r/tiny", "sim-h2r-tiny-999999"),
    (t_duplicate_clip, "metrics.per_clip[3].clip_id: duplicate clip id", "per_clip[0]"),
    (t_unknown_hash, "metrics.manifest_hash: sha256:", "not a known split manifest"),
    (t_split_mismatch, "metrics.split: 'sim-epic/tiny'", "is split 'sim-h2r/tiny'"),
    (t_other_splits_hash, "metrics.split: 'sim-h2r/tiny'", "is split 'sim-epic/tiny'"),
    (t_string_number, "metrics.per_clip[0].ssim: '0.6'", "expected number"),
    (t_bool_number, "metrics.aggregates.psnr.value: True", "expected"),
    (t_missing_field, "metrics.bootstrap: missing required field", ""),
    (t_missing_method_name, "method.name: missing required field", ""),
    (t_extra_top, "extra: unexpected field", ""),
    (t_extra_row_field, "metrics.per_clip[0].lpips: unexpected field", ""),
    (t_wrong_format, "format: 'h2r-bench.metrics' must be 'h2r-bench.submission'", ""),
    (t_wrong_version, "metrics.format_version: 1 must be 2", ""),
    (t_submission_v1, "format_version: 1, expected 3", "the motion and trajectory metrics: regenerate with `h2r-bench run`"),
    (t_fvd_zero, "metrics.aggregates.fvd.value: 0, but the submission's features", "give 812."),
    (t_fvd_interval, "metrics.aggregates.fvd.ci95: ", "bootstrap of the features gives"),
    (t_features_missing, "features: missing required field", ""),
    (t_sr_claim, "metrics.aggregates.sr: claimed, but no study scores file is attached", ""),
    (t_study_unchecked, "study: format 'h2r-bench.study-scores' v1, expected h2r-bench.human-scores v2", ""),
    (t_study_forged, "metrics.aggregates.sr: 100.0 [100.0, 100.0], the study says 0.0 [0.0, 0.0]", ""),
    (t_num_clips_float, "metrics.num_clips: 4.0 is not an integer", ""),
    (t_bidi_name, "method.name: holds the character U+202E (RIGHT-TO-LEFT OVERRIDE)", ""),
    (t_long_text, "metrics.model.config.notes: 5000 characters, more than 1000", ""),
    (t_big_bootstrap, "metrics.bootstrap.num_samples: 100000 is not an integer in [0, 10000]", ""),
    (t_negative_mse, "metrics.per_clip[2].mse: -0.01", "minimum"),
    (t_ssim_above_one, "metrics.per_clip[0].ssim: 1.2", "maximum"),
    (t_num_clips, "metrics.num_clips: 5 but per_clip has 4 rows", ""),
    (t_fvd_not_bracketed, "metrics.aggregates.fvd.ci95: [100, 200]", "does not bracket"),
    (t_fvd_n, "metrics.aggregates.fvd.n: 2", "4 clips"),
    (t_null_without_reason, "metrics.aggregates.fvd.reason: missing required field", ""),
    (t_null_hides_metric, "metrics.aggregates.mse.value: null but every per_clip row has mse", ""),
    (t_zero_for_missing, "metrics.aggregates.ssim.value: ", "no per_clip row has ssim"),
    (t_metric_partly_missing, "metrics.per_clip[1].psnr: missing in 1 rows", "every row"),
    (t_protocol, "metrics.protocol.fps: 30", "8"),
    (t_mode, "metrics.mode: 'i2v'", "h2r"),
    (t_bad_url, "method.url: 'javascript:alert(1)' does not match", ""),
    (t_bad_hash_format, "metrics.manifest_hash: md5:abc is not a known split manifest", ""),
    (t_psnr_over_cap, "metrics.per_clip[0].psnr: ", "psnr_cap_db (10)"),
    (t_embodiment_row, "metrics.per_clip[1].embodiment: 99", "clip_similarity, dreamsim_similarity"),
    (t_ci_reversed, "metrics.aggregates.fvd.ci95: ", "lower bound"),
    (t_bootstrap_seed, "metrics.aggregates.psnr.ci95: ", "seed=7"),
    (t_fvd_report, "metrics.fvd.value: 812.3", "but aggregates.fvd says 10.0"),
    (t_run_record, "metrics.run.split: 'sim-h2r/test' but metrics.split is 'sim-h2r/tiny'", ""),
    (t_row_ci_null, "metrics.aggregates.psnr.ci95: null", "bootstrap interval"),
    (t_top_array, "(top level): a JSON array, expected object", ""),
]


def test_untampered_submission_is_valid(board, put, submission):
    sub = validate_file(put(submission), board_dir=board)
    assert sub["metrics"]["per_clip"] == submission["metrics"]["per_clip"]


def test_ground_truth_is_valid_and_fvd_is_never_null(board, put, synth):
    validate_file(put(synth.submission("ground-truth", perfect=True, fvd=0.0)), board_dir=board)
    with pytest.raises(SubmissionError, match="fvd.value: null, but the features give FVD"):
        validate_file(put(synth.submission("no-fvd", fvd=None)), board_dir=board)
    no_ci = synth.submission("fvd-without-interval")
    no_ci["metrics"]["aggregates"]["fvd"]["ci95"] = None
    no_ci["metrics"]["fvd"].update(ci_low=None, ci_high=None)
    with pytest.raises(SubmissionError, match="fvd.ci95: None, but the bootstrap"):
        validate_file(put(no_ci), board_dir=board)


@pytest.mark.parametrize("tamper, field, detail", TAMPERINGS, ids=[t[0].__name__[2:] for t in TAMPERINGS])
def test_tampered_submission_is_rejected(board, put, submission, synth, tamper, field, detail):
    sub = copy.deepcopy(submission)
    sub = tamper(sub, synth) or sub
    path = board / "submissions" / "tampered.json"
    path.write_text(json.dumps(sub))
    with pytest.raises(SubmissionError) as info:
        validate_file(path, board_dir=board)
    matching = [p for p in info.value.problems if p.startswith(field) and detail in p]
    assert matching, f"no problem starting with {field!r} containing {detail!r} in {info.value.problems}"
    assert str(path) in str(info.value)


def _raw_with(submission, old: str, new: str) -> str:
    text = json.dumps(submission)
    assert old in text
    return text.replace(old, new, 1)


@pytest.mark.parametrize(
    "literal, field",
    [
        ("NaN", "metrics.per_clip[1].psnr: NaN is not a finite number"),
        ("Infinity", "metrics.per_clip[1].psnr: Infinity is not a finite number"),
        ("-Infinity", "metrics.per_clip[1].psnr: -Infinity is not a finite number"),
        ("1e999", "metrics.per_clip[1].psnr: a number too large for a 64-bit float (read as inf) is not"),
    ],
)
def test_non_finite_numbers_are_rejected(board, submission, literal, field):
    psnr = submission["metrics"]["per_clip"][1]["psnr"]
    path = board / "submissions" / "nan.json"
    path.write_text(_raw_with(submission, f'"psnr": {psnr!r}', f'"psnr": {literal}'))
    with pytest.raises(SubmissionError) as info:
        validate_file(path, board_dir=board)
    assert any(p.startswith(field) for p in info.value.problems), info.value.problems


def test_duplicate_json_keys_are_rejected(board, submission):
    path = board / "submissions" / "dup.json"
    path.write_text(_raw_with(submission, '"name": "copy-human", "description": "copy-human baseline"',
                              '"name": "copy-human", "name": "ground-truth", "description": "x"'))
    with pytest.raises(SubmissionError) as info:
        validate_file(path, board_dir=board)
    assert info.value.problems == ["metrics.model.name: duplicate key 'name' in one JSON object (keep exactly one)"]


def test_oversized_file_is_rejected_before_reading(board, monkeypatch):
    from h2r_bench import safejson

    path = board / "submissions" / "huge.json"
    with open(path, "wb") as f:  # sparse: 33 MiB without writing them
        f.truncate(33 * 2**20)
    monkeypatch.setattr(safejson, "loads", lambda *a, **k: pytest.fail("parsed an oversized file"))
    with pytest.raises(SubmissionError) as info:
        validate_file(path, board_dir=board)
    assert info.value.problems[0].startswith("(file): 34603008 bytes is over the 32 MiB limit")


def test_deep_nesting_is_rejected_without_recursion(board, submission):
    path = board / "submissions" / "deep.json"
    depth = 200_000
    path.write_text(_raw_with(submission, '"weights": null', '"weights": ' + "[" * depth + "]" * depth))
    with pytest.raises(SubmissionError) as info:
        validate_file(path, board_dir=board)
    assert info.value.problems == [f"(file): JSON nested {depth + 3} levels deep; at most 32 are allowed"]


@pytest.mark.parametrize(
    "data, field",
    [
        (b"\x80\x04\x95\x0b\x00\x00\x00\x00\x00\x00\x00}\x94\x8c\x01a\x94K\x01s.", "(file): not UTF-8"),  # a pickle
        (b'{"format": "h2r-bench.submission",', "(file): not valid JSON"),
        (b"", "(file): not valid JSON"),
    ],
    ids=["pickle", "truncated", "empty"],
)
def test_non_json_is_rejected(board, data, field):
    path = board / "submissions" / "bad.json"
    path.write_bytes(data)
    with pytest.raises(SubmissionError) as info:
        validate_file(path, board_dir=board)
    assert info.value.problems[0].startswith(field), info.value.problems


def test_every_problem_is_listed(board, submission):
    sub = copy.deepcopy(submission)
    sub["metrics"]["aggregates"]["psnr"]["value"] += 1
    sub["metrics"]["per_clip"][0]["clip_id"] = "nope"
    path = board / "submissions" / "two.json"
    path.write_text(json.dumps(sub))
    with pytest.raises(SubmissionError) as info:
        validate_file(path, board_dir=board)
    text = "\n".join(info.value.problems)
    # a clip-id mismatch is a cheap refusal: the numbers are not even looked at
    assert "clip ids not in split" in text and "missing" in text and "psnr" not in text
