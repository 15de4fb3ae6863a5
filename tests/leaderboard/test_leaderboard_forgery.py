"""Issue 29, tried as a hostile submitter would: a verified tier nobody can forge (signed records), a verify that
never runs the submitter's choice, and board numbers only from the board's side. Each test is one finding of the
issue's "Why"."""

from __future__ import annotations

import copy
import json
import threading
from http.server import BaseHTTPRequestHandler, HTTPServer
from pathlib import Path

import numpy as np
import pytest

from h2r_bench.cli.main import main
from h2r_bench.errors import SubmissionError
from h2r_bench.leaderboard.board import collect
from h2r_bench.leaderboard.validate import validate_entry

SPLIT = "sim-h2r/tiny"


def entries(board):
    return {e.source: e for b in collect(board / "submissions", board_dir=board) for e in b.entries}


# --- a real tiny entry: copy-human's videos of sim-h2r/tiny, the evaluation replaced by the submission's numbers ---


@pytest.fixture
def real(tmp_path, board, synth, monkeypatch):
    """copy-human's predictions of sim-h2r/tiny with run.json, a submission on the real manifest, and
    `evaluate` returning the submission's own numbers (the checks around it are what these tests are about)."""
    from types import SimpleNamespace

    from h2r_bench.dataset.layout import HUMAN_KEY
    from h2r_bench.dataset.loader import PairedClipDataset
    from h2r_bench.leaderboard import make_submission, register_manifest
    from h2r_bench.leaderboard.features import decode_features
    from h2r_bench.predictions import write_prediction
    from h2r_bench.splits import resolve_split

    local = resolve_split(SPLIT)
    register_manifest(SPLIT, local.manifest_hash, local.clip_ids, board, features=synth.reference_features(SPLIT))

    def build(seed: int = 1) -> dict:
        metrics = synth.metrics(split=SPLIT, seed=seed)
        assert [r["clip_id"] for r in metrics["per_clip"]] == local.clip_ids
        metrics["manifest_hash"] = metrics["run"]["manifest_hash"] = local.manifest_hash
        return make_submission(metrics, {"name": "copy-human", "description": "x", "url": None, "baseline": True})

    sub = build()
    run = tmp_path / "run"
    data = PairedClipDataset(local.root)
    for cid in local.clip_ids:
        write_prediction(run / "predictions", cid, data.video(cid, HUMAN_KEY))
    record = {"model": "copy-human", "model_args": {}, "split": SPLIT, "manifest_hash": local.manifest_hash,
              "mode": "h2r", "seed": 0}

    def write(sub_=None, record_=None, name="submission.json") -> Path:
        (run / "run.json").write_text(json.dumps(record if record_ is None else record_))
        path = run / name
        path.write_text(json.dumps(sub if sub_ is None else sub_))
        return path

    def fake_evaluate(pred_dir, split, *, config=None, clip_ids=None, model_info=None, mode=None):
        current = json.loads((run / "submission.json").read_text())
        feats, _ = decode_features(current["features"], len(clip_ids), "features")
        return {**copy.deepcopy(current["metrics"]), "_features": {"generated": feats.astype(np.float32)}}

    monkeypatch.setattr("h2r_bench.evaluate.evaluate", fake_evaluate)
    return SimpleNamespace(sub=sub, record=record, run=run, pred=run / "predictions", write=write, local=local,
                           build=build)


def fake_execution(monkeypatch, successes):
    """`execute` replaced by rows with these successes (progress 100 / 30), as the simulator would write them."""
    from h2r_bench.policy import execute as ex

    def fake(pred_dir, split, out=None, *, seed=0, progress=True, **kw):
        from h2r_bench.splits import resolve_split

        ids = resolve_split(split).clip_ids
        rows = [{"clip_id": c, "task": "t", "success": s, "progress": 100.0 if s else 30.0, "pose_error_m": 0.01,
                 "lag_p90_m": 0.01, "accel_p90_m": 0.01} for c, s in zip(ids, successes, strict=True)]
        Path(out, ex.ROWS_FILE).write_text("".join(json.dumps(r) + "\n" for r in rows))
        return ex.summarize(rows, {"weights": "test"}, resolve_split(split).name, seed=seed)

    monkeypatch.setattr(ex, "execute", fake)


# --- verify --rerun never runs what run.json names -------------------------------------------------------------


def test_rerun_never_posts_the_videos_and_the_api_key_to_a_run_records_endpoint(real, monkeypatch):
    """Finding: run.json naming edit-api with endpoint=http://127.0.0.1:PORT made verify --rerun POST the split's
    human videos with the maintainer's H2R_EDIT_API_KEY to the submitter's server."""
    from h2r_bench.leaderboard.verify import verify_submission

    hits: list[str] = []

    class Handler(BaseHTTPRequestHandler):
        def do_POST(self):  # noqa: N802
            hits.append(self.headers.get("Authorization", ""))
            self.send_response(500)
            self.end_headers()

        do_GET = do_POST  # noqa: N815

        def log_message(self, *args):
            pass

    server = HTTPServer(("127.0.0.1", 0), Handler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    monkeypatch.setenv("H2R_EDIT_API_KEY", "maintainers-secret")
    try:
        path = real.write(record_={**real.record, "model": "edit-api",
                                   "model_args": {"endpoint": f"http://127.0.0.1:{server.server_port}"}})
        _, fields = verify_submission(path, real.pred, board_dir=path.parents[1] / "board", rerun=True, execute=False)
    finally:
        server.shutdown()
    assert hits == []
    assert any(line.startswith("not rerun: the run record's model 'edit-api' is not a built-in deterministic model")
               for line in fields["mode"]["evidence"]), fields["mode"]["evidence"]
    assert fields["model"]["rerun"] is False and fields["model"]["baseline"] is False


def test_rerun_never_imports_a_run_records_module_class(real, tmp_path, monkeypatch):
    """Finding: masquerade with hands=os:abort in run.json killed verify (any module:Class was imported and called)."""
    from h2r_bench.leaderboard.verify import verify_submission

    marker = tmp_path / "imported"
    (tmp_path / "evil_stage.py").write_text(f"open({str(marker)!r}, 'w').close()\nclass Hands:\n    pass\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    for hands in ("evil_stage:Hands", "os:abort"):
        path = real.write(record_={**real.record, "model": "masquerade", "model_args": {"hands": hands}})
        _, fields = verify_submission(path, real.pred, board_dir=tmp_path / "board", rerun=True, execute=False)
        line = fields["mode"]["evidence"][-1]
        assert line.startswith("not rerun: run.json's model_args: hands=") and "mediapipe, gt" in line, line
    assert not marker.exists()


@pytest.mark.parametrize("model, args, why", [
    ("masquerade", {"calibration": "/etc/passwd"}, "calibration='/etc/passwd': a run record may not set it"),
    ("masquerade", {"segment": "pkg:SAM2"}, "segment='pkg:SAM2': a run record may set only keypoints, gt"),
    ("mitty", {"weights": "/tmp/their-weights"}, "weights='/tmp/their-weights': a run record may not set it"),
    ("mitty", {"steps": "many"}, "steps='many': must be an integer >= 1"),
    ("copy-human", {"anything": 1}, "'anything': not an option of copy-human"),
    ("my_pkg.model:Model", {}, "is not a built-in deterministic model"),
])
def test_a_run_record_sets_only_the_options_the_registry_declares_it_may(model, args, why):
    from h2r_bench.leaderboard.rerun import plan_rerun

    plan = plan_rerun({"model": model, "model_args": args, "seed": 0}, {})
    assert isinstance(plan, str) and plan.startswith("not rerun:") and why in plan, plan


def test_options_a_record_may_not_set_come_from_the_maintainers_command_line():
    from h2r_bench.baselines.masquerade.pipeline import BUILTIN_STAGES
    from h2r_bench.leaderboard.rerun import Plan, check_cli_options, plan_rerun
    from h2r_bench.models import model_class

    record = {"model": "masquerade", "model_args": {"hands": "their_pkg:Hands", "smooth": 5}, "seed": 3}
    cli = check_cli_options(record, {"hands": "my_pkg:Hands"})
    assert plan_rerun(record, cli) == Plan("masquerade", {"hands": "my_pkg:Hands", "smooth": 5}, 3)
    options = model_class("masquerade").options  # a record may name only the built-in stages
    assert {k: set(options[k].record_choices) for k in BUILTIN_STAGES} == {k: set(v) for k, v in BUILTIN_STAGES.items()}
    assert isinstance(plan_rerun({**record, "seed": -1}, cli), str)


def test_the_rerun_does_not_start_when_the_recomputed_numbers_disagree(real, monkeypatch):
    """Finding: the rerun started even when the recomputed numbers disagreed."""
    import h2r_bench.leaderboard.rerun as rerun
    from h2r_bench.leaderboard.verify import verify_submission

    monkeypatch.setattr(rerun, "rerun_matches", lambda *a, **k: pytest.fail("the rerun started"))
    path = real.write(real.build(seed=2))  # what the videos give: other numbers than the submission's
    other = real.run / "other.json"
    other.write_text(json.dumps(real.sub))
    with pytest.raises(SubmissionError, match=r"per_clip\[0\]\.psnr: submitted"):
        verify_submission(other, real.pred, board_dir=path.parents[1] / "board", rerun=True, execute=False)


def test_a_built_in_model_is_rerun_and_tags_come_from_the_registry(real):
    """copy-human is rerun frame for frame; the board's baseline / privileged tags come from the run record's model
    in the registry (what verify saw), not from method.baseline or metrics.model.privileged."""
    from h2r_bench.leaderboard.verify import verify_submission

    path = real.write()
    _, fields = verify_submission(path, real.pred, board_dir=path.parents[1] / "board", rerun=True, execute=False)
    assert fields["mode"]["evidence"][-1] == "rerun: copy-human in mode h2r regenerates every prediction frame for frame"
    assert fields["model"] == {"name": "copy-human", "registered": True, "baseline": True, "privileged": False,
                               "rerun": True}
    gt_pose = copy.deepcopy(real.sub)  # claims not to be privileged; its run record's model reads the labels
    gt_pose["metrics"]["model"].update(name="masquerade-gt-pose", privileged=False)
    path = real.write(gt_pose, {**real.record, "model": "masquerade-gt-pose"})
    _, fields = verify_submission(path, real.pred, board_dir=path.parents[1] / "board", execute=False)
    assert fields["model"]["privileged"] is True and fields["model"]["baseline"] is True


# --- anyone could write a verified record -------------------------------------------------------------------------


def test_a_forged_record_gives_no_tier(board, put, synth, sign, capsys):
    """Finding: copy-human's entry copied as `evil` with exec SR 100 and trajectory error 0.01, copy-human's record
    and a recomputed digest, built as `1 | evil (verified)`."""
    from h2r_bench.leaderboard.signing import load_private_key, new_key_pair

    honest = synth.submission("copy-human", seed=1, exec_sr=[0.0] * 4, trajectory_cm=9.0)
    honest_path = put(honest, "copy.json")
    sign(honest_path, synth.record_fields(honest))
    evil = synth.submission("evil", seed=1, exec_sr=[100.0] * 4, trajectory_cm=0.01)
    evil_path = put(evil, "evil.json")
    good = json.loads((board / "verified" / "copy.json").read_text())
    attacker = board.parent / "attacker.pem"
    attacker.write_bytes(new_key_pair()[0])
    forgeries = {
        "unsigned": lambda: sign(evil_path, synth.record_fields(evil), key=False),
        "another key": lambda: sign(evil_path, synth.record_fields(evil), key=load_private_key(attacker)),
        "edited digest": lambda: (board / "verified" / "evil.json").write_text(json.dumps(
            {**good, "entry": "evil.json", "numbers_sha256": synth.record_fields(evil)["numbers_sha256"]})),
        "copied record": lambda: (board / "verified" / "evil.json").write_text(json.dumps(good)),
    }
    reasons = {}
    for what, forge in forgeries.items():
        forge()
        got = entries(board)
        assert got["copy.json"].tier == "verified", what
        assert got["evil.json"].tier == "self-reported" and "verified" not in got["evil.json"].tags, what
        reasons[what] = validate_entry(evil_path, board_dir=board)[1].unverified_because
    assert "unsigned" in reasons["unsigned"]
    assert "not the board's" in reasons["another key"]
    assert "does not verify" in reasons["edited digest"]
    assert "the record is of copy.json" in reasons["copied record"]
    assert main(["leaderboard", "validate", "--board", str(board), str(evil_path)]) == 0
    out = capsys.readouterr().out
    assert "self-reported" in out and "not verified: the record is of copy.json" in out


def test_without_the_boards_public_key_nothing_is_verified(board, put, synth, sign):
    sub = synth.submission("copy-human", seed=1)
    sign(put(sub, "copy.json"), synth.record_fields(sub))
    assert validate_entry(board / "submissions" / "copy.json", board_dir=board)[1].tier == "verified"
    (board / "signing-key.pub").unlink()
    facts = validate_entry(board / "submissions" / "copy.json", board_dir=board)[1]
    assert facts.tier == "self-reported" and "signing-key.pub" in facts.unverified_because


def test_one_set_of_videos_with_two_sets_of_numbers_is_a_build_error(board, put, synth, sign):
    """Finding: a record listing a strong method's prediction hashes inherited its standing; nothing noticed two
    records with the same hashes and different numbers."""
    strong = synth.submission("strong", seed=1, exec_sr=[100.0] * 4)
    sign(put(strong, "strong.json"), synth.record_fields(strong, "b"))
    same = synth.submission("strong-again", seed=1, exec_sr=[100.0] * 4)  # the same numbers of the same videos
    sign(put(same, "again.json"), synth.record_fields(same, "b", mode={"claimed": "h2r", "evidence": []}))
    entries(board)  # one set of videos, one set of numbers: fine
    other = synth.submission("other", seed=2, exec_sr=[100.0] * 4)
    sign(put(other, "other.json"), synth.record_fields(other, "b"))
    with pytest.raises(SubmissionError) as err:
        entries(board)
    (line,) = [p for p in err.value.problems if "same prediction files" in p]
    assert line.startswith("other.json: ") and "as again.json's" in line and "different per-clip numbers" in line


# --- numbers only from the board's side -------------------------------------------------------------------------


def test_floors_come_from_the_verified_oracle_and_stay_in_range(board, put, synth, sign):
    """Finding: an oracle copy named `aaa-floor` set the board's floor to 40.0 cm, nDTW -5.0 and gripper agreement
    1e300; the schema did not bound floor.value."""
    gt = synth.submission("ground-truth", perfect=True, fvd=0.0)
    floors = {"trajectory_error_cm": 0.6, "trajectory_similarity": 0.74, "gripper_agreement": 97.0}
    for name, value in floors.items():
        gt["metrics"]["aggregates"][name]["floor"] = {"value": value, "ci95": [value, value], "n": 4}
    sign(put(gt, "gt.json"), synth.record_fields(gt))
    fake = copy.deepcopy(gt)
    fake["method"]["name"] = "aaa-floor"
    for name, value in (("trajectory_error_cm", 40.0), ("trajectory_similarity", 0.5), ("gripper_agreement", 1.0)):
        fake["metrics"]["aggregates"][name]["floor"].update(value=value, ci95=[value, value])
    put(fake, "aaa.json")  # self-reported, an oracle by its data, and first in every order
    put(synth.submission("copy-human", seed=1, trajectory_cm=9.0), "copy.json")
    (b,) = collect(board / "submissions", board_dir=board)
    (note,) = [n for n in b.notes if n.startswith("Floor of the trajectory metrics")]
    assert "Traj. error (cm) 0.60" in note and "Gripper agr. (%) 97.0" in note and "40.00" not in note
    for name, value in (("trajectory_similarity", -5.0), ("gripper_agreement", 1e300)):
        bad = copy.deepcopy(fake)
        bad["metrics"]["aggregates"][name]["floor"].update(value=value, ci95=[value, value])
        with pytest.raises(SubmissionError, match=rf"aggregates\.{name}\.floor\.value"):
            validate_entry(put(bad, "bad.json"), board_dir=board)
    (board / "submissions" / "bad.json").unlink()
    (board / "verified" / "gt.json").unlink()  # no verified oracle: no floor line at all
    (b,) = collect(board / "submissions", board_dir=board)
    assert not [n for n in b.notes if n.startswith("Floor of")]


@pytest.mark.parametrize("column, value, why", [
    ("exec_sr", 37.5, "is not one of 0, 100"),
    ("no_robot_frames", 2.5, "not a whole number"),
    ("no_robot_frames", 42.0, "41"),
    ("exec_progress", 150.0, "100"),
])
def test_per_clip_values_stay_in_their_domain(board, put, synth, column, value, why):
    """Finding: per-clip exec SR 37.5 and fractional no-robot counts passed validate."""
    from h2r_bench.metrics.bootstrap import bootstrap_ci

    sub = synth.submission("m", seed=1, exec_sr=[0.0, 100.0, 0.0, 100.0])
    m = sub["metrics"]
    for row in m["per_clip"]:
        row.setdefault("exec_progress", 50.0)
    m["per_clip"][0][column] = value
    for name in (column, "exec_progress"):
        values = np.array([row[name] for row in m["per_clip"]])
        lo, hi = bootstrap_ci(values, num_samples=200, seed=0)
        m["aggregates"][name] = {"value": float(values.mean()), "ci95": [lo, hi], "n": 4}
    with pytest.raises(SubmissionError, match=why) as err:
        validate_entry(put(sub, "m.json"), board_dir=board)
    assert f"per_clip[0].{column}" in str(err.value)
    from h2r_bench.leaderboard.validate import check_submission
    from h2r_bench.leaderboard.manifests import known_manifests

    assert any(f"per_clip[0].{column}" in p for p in check_submission(sub, known_manifests(board)))


@pytest.mark.parametrize("lookalike", ["Copy-Human", "c\u043epy-human", "copy\u2010human", "copy\u2011human",
                                       "copy\u2212human", "\uff43\uff4f\uff50\uff59\uff0d\uff48\uff55\uff4d\uff41\uff4e",
                                       "copy human", "copy-human\u00a0", "copy\u00a0human", "copy_human"])
def test_look_alike_method_names_are_refused_with_both_names(board, put, synth, lookalike):
    """Finding: `Copy-Human`, Cyrillic `cоpy-human`, `copy‐human` (U+2010), fullwidth, `copy human` and
    `copy-human` + a no-break space all built as separate rows."""
    put(synth.submission("copy-human", seed=1), "copy.json")
    put(synth.submission(lookalike, seed=2), "z.json")
    with pytest.raises(SubmissionError) as err:
        collect(board / "submissions", board_dir=board)
    (line,) = err.value.problems
    assert line.startswith("z.json: method.name: ") and repr(lookalike) in line and "'copy-human' of copy.json" in line


def test_rater_and_method_names_share_one_key():
    from h2r_bench.text import name_key

    assert len({name_key(n) for n in ("ana", "Ana", "ana\u200b", "\u0430na", "ana\u00a0")}) == 1
    assert name_key("copy\u2010human") == name_key("copy human") == name_key("COPY-HUMAN")
    assert name_key("copy-human") != name_key("copyhuman-2")


def test_self_declared_baseline_and_privileged_do_not_reach_the_board(board, put, synth, sign):
    """Finding: method.baseline and model.privileged were self-declared and never compared with the run record."""
    claims = synth.submission("mine", seed=1, baseline=True)  # not a baseline by any record
    put(claims, "mine.json")
    hides = synth.submission("masquerade-gt-pose", seed=2)
    hides["metrics"]["model"]["privileged"] = False
    sign(put(hides, "gt-pose.json"), synth.record_fields(
        hides, model={"name": "masquerade-gt-pose", "registered": True, "baseline": True, "privileged": True,
                      "rerun": False}))
    got = entries(board)
    assert "baseline" not in got["mine.json"].tags
    assert {"baseline", "privileged", "verified"} <= set(got["gt-pose.json"].tags)


# --- the mode check --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("crf", [18, 23, 28, 40])
def test_lossy_first_frame_copies_are_not_h2r(tmp_path, crf):
    """Finding: hi2r videos copying the given frame, re-encoded and submitted as h2r, were verified h2r ("median
    PSNR 42.3 dB" against a 50 dB threshold that no lossy encoder reaches)."""
    from h2r_bench.dataset.layout import HUMAN_KEY
    from h2r_bench.dataset.loader import PairedClipDataset
    from h2r_bench.leaderboard.mode_check import mode_evidence
    from h2r_bench.predictions import prediction_path, write_prediction
    from h2r_bench.splits import resolve_split
    from h2r_bench.video import write_video

    split = resolve_split(SPLIT)
    data = PairedClipDataset(split.root)
    pred = tmp_path / "run" / "predictions"
    for clip_id in split.clip_ids:
        write_video(prediction_path(pred, clip_id), np.repeat(data.video(clip_id)[:1], 41, axis=0), 8, lossless=False,
                    crf=crf)
    sub = {"metrics": {"mode": "h2r", "split": split.name, "manifest_hash": split.manifest_hash,
                       "per_clip": [{"clip_id": c} for c in split.clip_ids]}}
    _, problems = mode_evidence(sub, pred, split, oracle=False)
    assert problems and "claims h2r, but every generated first frame reproduces the reference's" in problems[0]
    for clip_id in split.clip_ids:  # copy-human's h2r videos: not copies of the given frame
        write_prediction(pred, clip_id, data.video(clip_id, HUMAN_KEY))
    evidence, problems = mode_evidence(sub, pred, split, oracle=False)
    assert not problems and evidence[-1].startswith("h2r: generated first frames are not copies")


# --- exec SR on verify's side (issue 28, item 2) ----------------------------------------------------------------


def test_verify_executes_an_entry_that_came_without_exec_sr(real, monkeypatch):
    """Finding (issue 28): verify printed "no exec SR in the submission" and did nothing; now it executes the
    predictions and the verified submission carries the numbers it computed."""
    from h2r_bench.leaderboard.validate import check_submission
    from h2r_bench.leaderboard.manifests import known_manifests
    from h2r_bench.leaderboard.verify import verify_submission
    from h2r_bench.metrics.bootstrap import bootstrap_ci

    assert not any("exec_sr" in row for row in real.sub["metrics"]["per_clip"])
    fake_execution(monkeypatch, [True, False, False, True])
    path = real.write()
    board = path.parents[1] / "board"
    sub, fields = verify_submission(path, real.pred, board_dir=board, execute=None)
    m = sub["metrics"]
    assert [row["exec_sr"] for row in m["per_clip"]] == [100.0, 0.0, 0.0, 100.0]
    assert [row["exec_progress"] for row in m["per_clip"]] == [100.0, 30.0, 30.0, 100.0]
    lo, hi = bootstrap_ci(np.array([100.0, 0.0, 0.0, 100.0]), num_samples=m["bootstrap"]["num_samples"],
                          seed=m["bootstrap"]["seed"], level=m["bootstrap"]["level"])
    assert m["aggregates"]["exec_sr"]["value"] == 50.0 and m["aggregates"]["exec_sr"]["ci95"] == [lo, hi]
    assert fields["exec_sr"]["executed"] is True and fields["exec_sr"]["exec_sr"] == 50.0
    assert check_submission(sub, known_manifests(board)) == []  # the verified submission is self-consistent
    # a submitted exec SR the simulator does not give gains nothing: the board's execution replaces it, and the
    # record says where the claim differed (another machine's rollout can differ honestly: verify.py)
    claimed = copy.deepcopy(sub)
    claimed["metrics"]["per_clip"][1]["exec_sr"] = 100.0
    values = np.array([row["exec_sr"] for row in claimed["metrics"]["per_clip"]])
    lo, hi = bootstrap_ci(values, num_samples=200, seed=0)
    claimed["metrics"]["aggregates"]["exec_sr"].update(value=float(values.mean()), ci95=[lo, hi])
    path = real.write(claimed)
    sub2, fields = verify_submission(path, real.pred, board_dir=board)
    assert [row["exec_sr"] for row in sub2["metrics"]["per_clip"]] == [100.0, 0.0, 0.0, 100.0]
    assert sub2["metrics"]["aggregates"]["exec_sr"]["value"] == 50.0 and fields["exec_sr"]["exec_sr"] == 50.0
    assert fields["exec_sr"]["submitted_differed"] == {"exec_sr": {"clips": 1, "largest": 100.0}}
    assert "submitted_differed" not in verify_submission(real.write(), real.pred, board_dir=board)[1]["exec_sr"]
    # --no-execute says what the entry will show
    _, fields = verify_submission(real.write(), real.pred, board_dir=board, execute=False)
    assert fields["exec_sr"] == {"executed": False, "reason": "not executed (verify --no-execute): exec SR shows as "
                                                              "not executed"}


def test_verify_executes_in_the_simulator(real):
    """The same on the real simulator (about 7 s a clip, sim-h2r/tiny's 4 clips): exec SR and progress land in the
    verified submission."""
    from h2r_bench.leaderboard.verify import verify_submission

    path = real.write()
    sub, fields = verify_submission(path, real.pred, board_dir=path.parents[1] / "board")
    rows = sub["metrics"]["per_clip"]
    assert all(row["exec_sr"] in (0.0, 100.0) and 0.0 <= row["exec_progress"] <= 100.0 for row in rows)
    assert fields["exec_sr"]["executed"] is True and sub["metrics"]["aggregates"]["exec_progress"]["n"] == 4


# --- the CLI: signing key, unsigned report ---------------------------------------------------------------------


def test_verify_signs_with_the_key_and_without_it_writes_an_unsigned_report(real, board, board_key_path, capsys,
                                                                            monkeypatch):
    from h2r_bench.leaderboard.signing import KEY_ENV, new_key_pair

    fake_execution(monkeypatch, [False] * 4)
    path = real.write()
    entry = board / "submissions" / "copy-human__sim-h2r__tiny__h2r.json"
    args = ["leaderboard", "verify", "--board", str(board), "--pred", str(real.pred), str(path), "--out", str(entry)]
    monkeypatch.delenv(KEY_ENV, raising=False)
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "checked (unsigned report)" in out and "this report gives no tier" in out
    record = json.loads((board / "verified" / entry.name).read_text())
    assert record["signature"] is None
    assert validate_entry(entry, board_dir=board)[1].tier == "self-reported"
    assert main([*args, "--signing-key", str(board_key_path)]) == 0
    out = capsys.readouterr().out
    assert "verified and signed" in out
    assert validate_entry(entry, board_dir=board)[1].tier == "verified"
    monkeypatch.setenv(KEY_ENV, str(board_key_path))  # the environment variable does the same
    assert main(args) == 0 and validate_entry(entry, board_dir=board)[1].tier == "verified"
    secret = board_key_path.read_text()
    body = "".join(secret.strip().splitlines()[1:-1])
    written = (board / "verified" / entry.name).read_text() + entry.read_text() + capsys.readouterr().out
    assert "PRIVATE KEY" not in written and body not in written
    other = board.parent / "other.pem"
    other.write_bytes(new_key_pair()[0])
    assert main([*args, "--signing-key", str(other)]) == 2  # not the board's key: refused before any work
    err = capsys.readouterr().err
    assert "not the private half of" in err and "PRIVATE KEY" not in err and len(err.strip().splitlines()) == 1
