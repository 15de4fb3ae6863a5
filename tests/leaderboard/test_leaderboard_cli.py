"""`h2r-bench leaderboard validate | build | add-manifest` through the real entry point."""

from __future__ import annotations

import json

from h2r_bench.cli.main import main


def test_validate_ok_and_rejected(board, put, synth, capsys):
    good = put(synth.submission("good"), "good.json")
    assert main(["leaderboard", "validate", str(good), "--board", str(board)]) == 0
    out = capsys.readouterr().out
    assert out == f"{good}: ok (good on sim-h2r/tiny, mode h2r, 4 clips, self-reported)\n"

    bad_sub = synth.submission("bad")
    bad_sub["metrics"]["aggregates"]["psnr"]["value"] = 17.3
    bad = board / "bad.json"
    bad.write_text(json.dumps(bad_sub))
    assert main(["leaderboard", "validate", str(good), str(bad), "--board", str(board)]) == 2
    captured = capsys.readouterr()
    assert f"{good}: ok" in captured.out
    assert "metrics.aggregates.psnr.value: 17.3 does not match the mean of per_clip psnr" in captured.err
    assert str(bad) in captured.err

    assert main(["leaderboard", "validate", str(bad), str(bad), "--board", str(board)]) == 2
    assert "2 of 2 files" in capsys.readouterr().err


def test_build_and_check(board, put, synth, tmp_path, capsys):
    put(synth.submission("ground-truth", perfect=True, fvd=0.0), "gt.json")
    put(synth.submission("copy-human"), "copy.json")
    out = tmp_path / "site"
    args = ["leaderboard", "build", "--board", str(board), "--out", str(out)]
    assert main(args) == 0
    assert (out / "README.md").is_file() and (out / "index.html").is_file()
    capsys.readouterr()
    assert main(args + ["--check"]) == 0  # an up-to-date board passes
    assert "out of date" not in capsys.readouterr().out
    (out / "index.html").write_text("old")
    assert main(args + ["--check"]) == 1  # a modified board file fails, named; nothing is written
    text = capsys.readouterr().out
    assert f"{out / 'index.html'}: out of date" in text and f"{out / 'README.md'}: up to date" in text
    assert f"out of date: {out / 'index.html'};" in text
    assert (out / "index.html").read_text() == "old"
    (out / "README.md").unlink()  # a missing board file is out of date too
    assert main(args + ["--check"]) == 1 and not (out / "README.md").exists()
    assert f"out of date: {out / 'README.md'}, {out / 'index.html'};" in capsys.readouterr().out


def test_add_manifest(board, synth, tmp_path, capsys):
    src = tmp_path / "m.json"
    src.write_text(json.dumps({"split": "sim-h2r/test", "manifest_hash": synth.fake_hash("test"),
                               "clip_ids": ["c0", "c1"]}))
    assert main(["leaderboard", "add-manifest", str(src), "--board", str(board)]) == 0
    assert json.loads((board / "manifests" / "sim-h2r__test.json").read_text())["clip_ids"] == ["c0", "c1"]
    src.write_text(json.dumps({"split": "sim-h2r/test", "manifest_hash": "nope", "clip_ids": []}))
    assert main(["leaderboard", "add-manifest", str(src), "--board", str(board)]) == 2
    err = capsys.readouterr().err
    assert "manifest_hash: 'nope'" in err and "clip_ids:" in err
