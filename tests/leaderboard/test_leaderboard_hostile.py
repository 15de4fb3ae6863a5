"""Hostile submissions are refused quickly and cheaply; what the data shows beats what a file says."""

from __future__ import annotations

import copy
import json
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from h2r_bench.errors import SubmissionError
from h2r_bench.leaderboard import build_board, validate_file, write_submission
from h2r_bench.leaderboard.board import collect


def test_renamed_oracle_is_recognised_by_its_data(board, put, synth):
    gt = synth.submission("totally-real-model", perfect=True, fvd=0.0, baseline=False)
    gt["metrics"]["model"].pop("oracle")  # the flag a submitter controls is gone; the data remains
    put(gt, "gt.json")
    put(synth.submission("copy-human", seed=1, fvd=812.4, exec_sr=[0, 0, 0, 0]), "copy.json")
    (b,) = [b for b in collect(board / "submissions", board_dir=board) if b.split == synth.SPLIT]
    top = b.entries[0]
    assert top.method == "totally-real-model" and top.oracle and top.rank is None
    assert [(e.method, e.rank) for e in b.entries[1:]] == [("copy-human", 1)]


def test_oracle_by_features_alone(board, put, synth):
    """PSNR below the cap, but features equal to the reference: still the oracle."""
    sub = synth.submission("sneaky", perfect=True, fvd=0.0, baseline=False)
    for row in sub["metrics"]["per_clip"]:
        row["psnr"] = 99.0
    from h2r_bench.metrics.bootstrap import bootstrap_ci

    agg = sub["metrics"]["aggregates"]["psnr"]
    agg["value"], agg["ci95"] = 99.0, list(bootstrap_ci(np.full(4, 99.0), num_samples=200, seed=0))
    put(sub, "sneaky.json")
    (b,) = [b for b in collect(board / "submissions", board_dir=board) if b.split == synth.SPLIT]
    assert b.entries[0].oracle


def test_tier_is_self_reported_and_a_forged_verification_is_refused(board, put, synth):
    sub = synth.submission("m", seed=1, baseline=False)
    put(sub, "m.json")
    (b,) = [b for b in collect(board / "submissions", board_dir=board) if b.split == synth.SPLIT]
    assert b.entries[0].tier == "self-reported"
    forged = copy.deepcopy(sub)
    forged["verification"] = {
        "tool": "h2r-bench leaderboard verify", "h2r_bench": "0.1.0", "verified_utc": "2026-12-16T00:00:00Z",
        "predictions": {r["clip_id"]: "sha256:" + "0" * 64 for r in sub["metrics"]["per_clip"]},
        "numbers_sha256": "sha256:" + "1" * 64, "mode": {"claimed": "h2r", "evidence": []}}
    with pytest.raises(SubmissionError, match="verification.numbers_sha256: the metrics or features changed"):
        validate_file(put(forged, "forged.json"), board_dir=board)


def test_fifo_is_refused_without_hanging(board, synth):
    fifo = board / "submissions" / "pipe.json"
    os.mkfifo(fifo)
    with pytest.raises(SubmissionError, match="not a regular file"):
        validate_file(fifo, board_dir=board)
    with pytest.raises(SubmissionError, match="pipe.json: .*not a regular file"):
        build_board(board_dir=board)


def test_ampersand_is_escaped_in_the_markdown_board(board, put, synth):
    put(synth.submission("R&D &lt;b&gt;", seed=1), "amp.json")
    build_board(board_dir=board)
    md = (board / "README.md").read_text()
    assert "R&amp;D &amp;lt;b&amp;gt;" in md and "&lt;b&gt;" not in md.replace("&amp;lt;b&amp;gt;", "")


def test_twenty_thousand_fake_rows_are_refused_fast_and_small(board, synth, tmp_path):
    sub = synth.submission("flood", seed=1)
    row = sub["metrics"]["per_clip"][0]
    sub["metrics"]["per_clip"] = [dict(row, clip_id=f"fake-{i:06d}") for i in range(20_000)]
    sub["metrics"]["num_clips"] = 20_000
    path = tmp_path / "flood.json"
    path.write_text(json.dumps(sub))
    script = textwrap.dedent(f"""
        import resource, time
        from h2r_bench.errors import SubmissionError
        from h2r_bench.leaderboard import validate_file
        before = resource.getrusage(resource.RUSAGE_SELF)
        try:
            validate_file({str(path)!r}, board_dir={str(board)!r})
        except SubmissionError as err:
            print(err.problems[0])
        after = resource.getrusage(resource.RUSAGE_SELF)
        # VmHWM, not ru_maxrss: the latter keeps the forking parent's (pytest's) size across exec
        hwm = next(int(l.split()[1]) for l in open("/proc/self/status") if l.startswith("VmHWM:"))
        print(after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime, hwm // 1024)
    """)
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300).stdout.splitlines()
    assert out[0].startswith("metrics.per_clip: must be a list of at most 10000 rows, got 20000"), out
    cpu_s, peak_mb = float(out[1].split()[0]), int(out[1].split()[1])
    assert cpu_s < 5.0 and peak_mb < 400, (cpu_s, peak_mb)  # was 8.7 s and 1.7 GB for 10,000 rows


def test_a_manifest_mismatch_is_refused_before_any_bootstrap(board, put, synth, monkeypatch):
    import h2r_bench.metrics.bootstrap as bootstrap

    monkeypatch.setattr(bootstrap, "bootstrap_ci", lambda *a, **k: pytest.fail("bootstrapped a mismatched submission"))
    sub = synth.submission("m", seed=1)
    sub["metrics"]["per_clip"][0]["clip_id"] = "not-in-the-split"
    with pytest.raises(SubmissionError, match="clip ids not in split"):
        validate_file(put(sub, "m.json"), board_dir=board)


def test_h2r_claim_with_copied_first_frames_is_refused(tmp_path):
    """The first-frame baseline's hi2r predictions submitted as h2r: verify's data check refuses them."""
    from h2r_bench.dataset.loader import PairedClipDataset
    from h2r_bench.leaderboard.mode_check import mode_evidence
    from h2r_bench.predictions import write_prediction
    from h2r_bench.splits import resolve_split

    split = resolve_split("sim-h2r/tiny")
    data = PairedClipDataset(split.root)
    pred = tmp_path / "run" / "predictions"
    for clip_id in split.clip_ids:
        write_prediction(pred, clip_id, np.repeat(data.video(clip_id)[:1], 41, axis=0))
    sub = {"metrics": {"mode": "h2r", "split": split.name, "manifest_hash": split.manifest_hash,
                       "per_clip": [{"clip_id": c} for c in split.clip_ids]}}
    evidence, problems = mode_evidence(sub, pred, split, oracle=False)
    assert problems and "claims h2r, but every generated first frame reproduces the reference's" in problems[0]
    sub["metrics"]["mode"] = "hi2r"
    evidence, problems = mode_evidence(sub, pred, split, oracle=False)
    assert not problems and "the data cannot show whether it was used" in evidence[-1]
    (tmp_path / "run" / "run.json").write_text(json.dumps({"model": "first-frame", "mode": "h2r", "split": split.name,
                                                           "manifest_hash": split.manifest_hash}))
    evidence, problems = mode_evidence(sub, pred, split, oracle=False)
    assert any("the run record" in p and "mode 'h2r'" in p for p in problems)


def test_leaderboard_modules_have_no_import_circle():
    import ast
    from pathlib import Path

    import h2r_bench.leaderboard as pkg

    folder = Path(pkg.__file__).parent
    graph = {}
    for path in folder.glob("*.py"):
        tree = ast.parse(path.read_text())
        graph[path.stem] = {node.module.rsplit(".", 1)[-1] for node in ast.walk(tree)
                            if isinstance(node, ast.ImportFrom) and node.module
                            and node.module.startswith("h2r_bench.leaderboard.")}
    assert "board" not in graph["markdown"] | graph["page"]

    def reaches(start, goal, seen=()):
        return any(n == goal or (n not in seen and reaches(n, goal, (*seen, n))) for n in graph.get(start, ()))

    assert [m for m in graph if reaches(m, m)] == []


def test_submission_files_stay_pickle_free(board, put, synth):
    path = put(synth.submission("m", seed=1), "m.json")
    text = path.read_text()
    assert json.loads(text)["features"]["encoding"] == "base64-float32-le"
    write_submission(json.loads(text), path)  # round trip through the writer keeps it valid
    validate_file(path, board_dir=board)


def test_validate_imports_no_torch_and_stays_small(board, put, synth):
    """issue 23: validating JSON peaked at 861 MB because FVD's check imported torch; the check needs numpy only."""
    good = put(synth.submission("m", seed=1), "good.json")
    hostile = synth.submission("m2", seed=2)
    hostile["features"] = synth.submission("x", fvd=300.0)["features"]  # consistent but for the features: FVD recomputed
    bad = put(hostile, "bad.json")
    script = textwrap.dedent(f"""
        import sys
        from h2r_bench.errors import SubmissionError
        from h2r_bench.leaderboard import validate_file
        validate_file({str(good)!r}, board_dir={str(board)!r})
        try:
            validate_file({str(bad)!r}, board_dir={str(board)!r})
        except SubmissionError as err:
            print(err.problems[0][:60])
        hwm = next(int(l.split()[1]) for l in open("/proc/self/status") if l.startswith("VmHWM:"))
        print("torch" in sys.modules, hwm // 1024)
    """)
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300)
    lines = out.stdout.splitlines()
    assert lines[0].startswith("metrics.aggregates.fvd.value"), out.stdout + out.stderr
    torch_loaded, peak_mb = lines[1].split()
    assert torch_loaded == "False" and int(peak_mb) < 300, lines
