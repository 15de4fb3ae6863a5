"""`make board`'s stamps: an entry whose inputs are unchanged is left alone; a change names what changed."""

from __future__ import annotations

import json
import shutil

import pytest

from h2r_bench.predictions import finished_clips, prediction_hashes

from h2r_bench.leaderboard import regenerate
from h2r_bench.leaderboard.regenerate import BOARD_RUNS, BoardRun, load_stamp, stage_inputs, stale, write_stamp


def test_the_board_runs_every_baseline_in_its_modes_on_every_test_split():
    names = {e.name for e in BOARD_RUNS}
    for split in ("sim-h2r__test", "sim-epic__seen", "sim-epic__unseen"):
        for model, modes in (("ground-truth", ["h2r"]), ("copy-human", ["h2r"]), ("first-frame", ["hi2r"]),
                             ("masquerade-gt-pose", ["h2r", "hi2r"]), ("masquerade", ["h2r", "hi2r"]),
                             ("mitty", ["h2r", "hi2r"])):
            for mode in modes:
                assert f"{model}__{split}__{mode}" in names


def test_stale_names_what_changed():
    inputs = {"model": "copy-human", "manifest_hash": "sha256:a", "evaluate_code": "sha256:b"}
    assert stale(None, "evaluate", inputs) == "no stamp"
    assert stale({"generate": dict(inputs)}, "verify", inputs) == "no verify since the last run"
    assert stale({"evaluate": dict(inputs, seconds=3.0)}, "evaluate", inputs) is None
    assert stale({"evaluate": dict(inputs, evaluate_code="sha256:old")}, "evaluate", inputs) == \
        "metric or simulator code changed"
    assert stale({"evaluate": dict(inputs, manifest_hash="x", evaluate_code="y")}, "evaluate", inputs) == \
        "split manifest, metric or simulator code changed"


def test_an_unchanged_entry_is_up_to_date_and_a_change_redoes_what_it_touches(tmp_path, monkeypatch):
    """The stamp logic on a tiny split, with the stages' commands recorded instead of run."""
    entry = BoardRun("copy-human", "sim-h2r/tiny", "h2r")
    monkeypatch.setattr(regenerate, "BOARD_RUNS", (entry,))
    runs, board = tmp_path / "runs", tmp_path / "board"
    calls = []

    def fake_call(cmd, log):
        verb = " ".join(cmd[3:5]) if cmd[3] == "leaderboard" else cmd[3] + (" --resume" if "--resume" in cmd else "")
        calls.append(verb)
        if verb == "run":  # what `h2r-bench run --execute` leaves behind
            out = runs / entry.name
            (out / "predictions").mkdir(parents=True)
            (out / "predictions" / "sim-h2r-tiny-000000.mp4").write_bytes(b"video")
            (out / "execute.json").write_text("{}")
        elif verb == "leaderboard verify":  # the board's record: it lists the prediction files it verified
            record = board / "verified" / f"{entry.name}.json"
            record.parent.mkdir(parents=True, exist_ok=True)
            pred = runs / entry.name / "predictions"
            record.write_text(json.dumps({"predictions": prediction_hashes(pred, sorted(finished_clips(pred)))}))

    monkeypatch.setattr(regenerate, "_call", fake_call)
    # a record signed by the board's key checks (tests/leaderboard/test_leaderboard_forgery.py); here: its text says
    monkeypatch.setattr(regenerate, "record_fails",
                        lambda record: None if record.read_text().startswith('{"predictions"') else "rotated key")
    first = regenerate.regenerate(runs, board)
    assert [why for *_, why in first] == ["no run", "generate redone", "generate redone"]
    assert calls == ["run", "leaderboard verify"]
    second = regenerate.regenerate(runs, board)
    assert [why for *_, why in second] == ["up to date"] * 3 and len(calls) == 2
    # a changed prediction file (e.g. copied in by hand) is evaluated and verified again; nothing is regenerated
    (runs / entry.name / "predictions" / "sim-h2r-tiny-000000.mp4").write_bytes(b"other video")
    assert [why for *_, why in regenerate.regenerate(runs, board, dry_run=True)] == \
        ["up to date", "prediction files changed", "evaluate redone"]
    regenerate.regenerate(runs, board)
    assert calls[2:] == ["run --resume", "leaderboard verify"]
    # new metric code: evaluated again, not regenerated; new model code: generated again
    stamp = load_stamp(runs / entry.name)
    stamp["evaluate"]["evaluate_code"] = "sha256:older"
    write_stamp(runs / entry.name, stamp)
    assert [why for *_, why in regenerate.regenerate(runs, board, dry_run=True)] == \
        ["up to date", "metric or simulator code changed", "evaluate redone"]
    stamp["generate"]["generate_code"] = "sha256:older"
    write_stamp(runs / entry.name, stamp)
    assert regenerate.regenerate(runs, board, dry_run=True)[0][2] == "model code changed"
    # a record that no longer checks (e.g. after a key rotation) is verified again, nothing else
    stamp["generate"]["generate_code"] = stage_inputs(entry, runs / entry.name)["generate"]["generate_code"]
    stamp["evaluate"]["evaluate_code"] = stage_inputs(entry, runs / entry.name)["evaluate"]["evaluate_code"]
    write_stamp(runs / entry.name, stamp)
    (board / "verified" / f"{entry.name}.json").write_text("signed by the old key")
    assert [why for *_, why in regenerate.regenerate(runs, board, dry_run=True)] == ["up to date", "up to date",
                                                                                     "rotated key"]
    (board / "verified" / f"{entry.name}.json").unlink()
    stamp = load_stamp(runs / entry.name)
    assert [why for *_, why in regenerate.regenerate(runs, board, force=True, dry_run=True)] == ["forced"] * 3


def test_a_fresh_clone_trusts_the_board_s_stamps_until_something_changed(tmp_path, monkeypatch):
    """The board keeps each verified entry's stamp (``<board>/stamps/``, committed): another machine with no run
    folders finds the entry up to date while its model, split, code and record are unchanged, and generates it
    again once one of them changed (its videos are not on this machine)."""
    entry = BoardRun("copy-human", "sim-h2r/tiny", "h2r")
    monkeypatch.setattr(regenerate, "BOARD_RUNS", (entry,))
    runs, board = tmp_path / "runs", tmp_path / "board"
    calls = []

    def fake_call(cmd, log):
        calls.append(cmd[3])
        out = runs / entry.name
        if cmd[3] == "run":
            (out / "predictions").mkdir(parents=True, exist_ok=True)
            (out / "predictions" / "sim-h2r-tiny-000000.mp4").write_bytes(b"video")
            (out / "execute.json").write_text("{}")
        else:
            record = board / "verified" / f"{entry.name}.json"
            record.parent.mkdir(parents=True, exist_ok=True)
            record.write_text(json.dumps({"predictions": prediction_hashes(out / "predictions", [
                "sim-h2r-tiny-000000"])}))

    monkeypatch.setattr(regenerate, "_call", fake_call)
    monkeypatch.setattr(regenerate, "record_fails", lambda record: None)
    regenerate.regenerate(runs, board)
    assert calls == ["run", "leaderboard"]
    board_stamp = load_stamp(board / "stamps", f"{entry.name}.json")
    assert board_stamp == load_stamp(runs / entry.name) and "verify" in board_stamp
    shutil.rmtree(runs)  # another machine: a clone of the board, no runs
    assert [why for *_, why in regenerate.regenerate(runs, board)] == ["up to date"] * 3 and len(calls) == 2
    # a record that lists other files than the stamp's is not covered; nor is a stamp of older metric code
    record = board / "verified" / f"{entry.name}.json"
    kept = record.read_text()
    record.write_text(json.dumps({"predictions": {"sim-h2r-tiny-000000": "sha256:" + "0" * 64}}))
    assert regenerate.regenerate(runs, board, dry_run=True)[0][2] == "no run"
    record.write_text(kept)
    write_stamp(board / "stamps", {**board_stamp, "evaluate": {**board_stamp["evaluate"], "evaluate_code": "sha256:x"}},
                f"{entry.name}.json")
    assert regenerate.regenerate(runs, board, dry_run=True)[0][2] == "no run"
    # a board whose record no longer checks (a rotated key) is not covered either
    write_stamp(board / "stamps", board_stamp, f"{entry.name}.json")
    monkeypatch.setattr(regenerate, "record_fails", lambda record: "rotated key")
    assert regenerate.regenerate(runs, board, dry_run=True)[0][2] == "no run"


@pytest.mark.parametrize("name", ["stamp.json"])
def test_a_broken_stamp_counts_as_none(tmp_path, name):
    (tmp_path / name).write_text("{not json")
    assert load_stamp(tmp_path) is None


def test_adopt_keeps_the_videos_of_a_run_without_a_stamp(tmp_path, monkeypatch):
    """`--adopt`: a run made before stamps (its run record this entry's, on today's split) is evaluated and verified
    again instead of generated again; verify's rerun then proves the videos."""
    import json

    from h2r_bench.splits import resolve_split

    entry = BoardRun("copy-human", "sim-h2r/tiny", "h2r")
    folder = tmp_path / "runs" / entry.name
    (folder / "predictions").mkdir(parents=True)
    (folder / "execute.json").write_text("{}")
    record = {"model": "copy-human", "model_args": {}, "split": "sim-h2r/tiny", "mode": "h2r", "limit": None,
              "manifest_hash": resolve_split("sim-h2r/tiny").manifest_hash}
    (folder / "run.json").write_text(json.dumps(record))
    monkeypatch.setattr(regenerate, "BOARD_RUNS", (entry,))
    monkeypatch.setattr(regenerate, "record_fails", lambda record: None)
    whys = [why for *_, why in regenerate.regenerate(tmp_path / "runs", tmp_path / "board", dry_run=True, adopt=True)]
    assert whys == ["up to date", "adopted: evaluated again", "evaluate redone"]
    plain = regenerate.regenerate(tmp_path / "runs", tmp_path / "board", dry_run=True)
    assert plain[0][2] == "no stamp"
    (folder / "run.json").write_text(json.dumps({**record, "limit": 2}))  # a trial run is never adopted
    assert regenerate.regenerate(tmp_path / "runs", tmp_path / "board", dry_run=True, adopt=True)[0][2] == "no stamp"


def test_an_entry_is_stamped_with_its_own_adapter_not_every_baseline():
    from h2r_bench.leaderboard.regenerate import GENERATE_CODE, model_code

    assert "h2r_bench.baselines" not in GENERATE_CODE  # an edit-API change regenerates no Masquerade entry
    assert model_code("copy-human") == model_code("first-frame") == ("h2r_bench.baselines.trivial",)
    assert model_code("masquerade") == model_code("masquerade-gt-pose") == ("h2r_bench.baselines.masquerade",
                                                                            "h2r_bench.envs")
    assert model_code("mitty") == ("h2r_bench.baselines.mitty",)


def test_a_record_that_today_s_code_reproduces_stands_without_verifying_again(tmp_path, monkeypatch):
    """Early cutoff: changed metric code scores the videos again, but where every number, the prediction files, the
    exec estimator and the model facts come out as the board's record has them, verify (the model's rerun and a
    second execution) is not redone; one number of difference, or another leaderboard code, and it is."""
    from h2r_bench.leaderboard.rerun import model_facts

    entry = BoardRun("copy-human", "sim-h2r/tiny", "h2r")
    monkeypatch.setattr(regenerate, "BOARD_RUNS", (entry,))
    runs, board = tmp_path / "runs", tmp_path / "board"
    out = runs / entry.name
    calls, psnr = [], [20.0]

    def scored():  # what `h2r-bench run --execute` (and `--resume`) writes: the metrics follow today's "code"
        made = {"created_utc": f"2026-12-25T14:{len(calls):02d}:00Z", "environment": {"platform": f"host {len(calls)}"}}
        sub = {"method": {"name": "copy-human"}, "features": {"dim": 400},
               "metrics": {"model": {"name": "copy-human"}, "per_clip": [{"clip_id": "sim-h2r-tiny-000000",
                                                                          "psnr": psnr[0], "exec_sr": 0.0}],
                           **made}}  # each scoring: another time, perhaps another machine; the same numbers
        (out / "submission.json").write_text(json.dumps(sub))
        (out / "execute.json").write_text(json.dumps({"exec_sr": {"value": 0.0}, "exec_progress": {"value": 1.5},
                                                      "estimator": {"sha256": "sha256:e"}}))
        (out / "run.json").write_text(json.dumps({"model": "copy-human"}))

    def fake_call(cmd, log):
        calls.append(cmd[3] + (" --resume" if "--resume" in cmd else ""))
        if cmd[3] == "run":
            if "--resume" not in cmd:
                (out / "predictions").mkdir(parents=True, exist_ok=True)
                (out / "predictions" / "sim-h2r-tiny-000000.mp4").write_bytes(b"video")
            scored()
        else:  # verify: the board's entry and its record
            sub = json.loads((out / "submission.json").read_text())
            (board / "submissions").mkdir(parents=True, exist_ok=True)
            (board / "submissions" / f"{entry.name}.json").write_text(json.dumps(sub))
            (board / "verified").mkdir(parents=True, exist_ok=True)
            (board / "verified" / f"{entry.name}.json").write_text(json.dumps({
                "predictions": prediction_hashes(out / "predictions", ["sim-h2r-tiny-000000"]),
                "model": model_facts({"model": "copy-human"}, sub, True),
                "exec_sr": {"executed": True, "exec_sr": 0.0, "exec_progress": 1.5,
                            "estimator": {"sha256": "sha256:e"}}}))

    monkeypatch.setattr(regenerate, "_call", fake_call)
    monkeypatch.setattr(regenerate, "record_fails", lambda record: None)
    regenerate.regenerate(runs, board)
    assert calls == ["run", "leaderboard"]

    def new_metric_code():
        stamp = load_stamp(out)
        stamp["evaluate"]["evaluate_code"] = "sha256:older"
        write_stamp(out, stamp)

    new_metric_code()  # a refactor: the same numbers
    report = regenerate.regenerate(runs, board)
    assert calls[2:] == ["run --resume"] and report[2][2] == regenerate.STANDS
    assert load_stamp(out)["verify"]["record_stands"] is True
    assert load_stamp(board / "stamps", f"{entry.name}.json") == load_stamp(out)
    assert [why for *_, why in regenerate.regenerate(runs, board)] == ["up to date"] * 3
    psnr[0] = 20.5  # a change that moves a number: verified again
    new_metric_code()
    regenerate.regenerate(runs, board)
    assert calls[3:] == ["run --resume", "leaderboard"]
    # the same numbers, but the leaderboard code that wrote the record is not today's: verified again
    board_stamp = load_stamp(board / "stamps", f"{entry.name}.json")
    write_stamp(board / "stamps", {**board_stamp, "verify": {**board_stamp["verify"], "verify_code": "sha256:x"}},
                f"{entry.name}.json")
    new_metric_code()
    regenerate.regenerate(runs, board)
    assert calls[5:] == ["run --resume", "leaderboard"]
    # another machine (no runs): generated again; the same files and numbers, so the record stands there too
    shutil.rmtree(runs)
    board_stamp = load_stamp(board / "stamps", f"{entry.name}.json")
    older = {**board_stamp, "evaluate": {**board_stamp["evaluate"], "evaluate_code": "sha256:older"}}
    write_stamp(board / "stamps", older, f"{entry.name}.json")
    report = regenerate.regenerate(runs, board)
    assert calls[7:] == ["run"] and report[2][2] == regenerate.STANDS
