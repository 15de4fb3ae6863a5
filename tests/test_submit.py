"""The researcher's path (issue 22): own mp4 files -> `eval` -> submission.json -> `verify` -> a verified board row."""

from __future__ import annotations

import json
import shutil
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest

from h2r_bench.cli.main import main


def _write_mp4(path: Path, frames: np.ndarray, fps: int = 8) -> None:
    """What a researcher's own script writes: plain PyAV, lossy H.264 yuv420p (not h2r-bench's writer)."""
    import av

    with av.open(str(path), mode="w") as container:
        stream = container.add_stream("libx264", rate=Fraction(fps))
        stream.width, stream.height, stream.pix_fmt = frames.shape[2], frames.shape[1], "yuv420p"
        for frame in frames:
            container.mux(stream.encode(av.VideoFrame.from_ndarray(frame, format="rgb24")))
        container.mux(stream.encode())


def _read_mp4(path: Path) -> np.ndarray:
    import av

    with av.open(str(path)) as container:
        return np.stack([f.to_ndarray(format="rgb24") for f in container.decode(video=0)])


def _my_model(inputs: Path, pred: Path) -> list[str]:
    """A 'model' run outside h2r-bench on the exported inputs: the human video, a little darker."""
    pred.mkdir(parents=True)
    listing = json.loads((inputs / "inputs.json").read_text())
    for clip in listing["clips"]:
        human = _read_mp4(inputs / clip["human"])
        _write_mp4(pred / f"{clip['clip_id']}.mp4", (human * 0.9).astype(np.uint8))
    return [c["clip_id"] for c in listing["clips"]]


def test_data_clips_lists_the_files_to_generate(capsys):
    assert main(["data", "clips", "sim-h2r/tiny"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in lines] == [f"sim-h2r-tiny-00000{i}" for i in range(4)]
    assert lines[1].split(None, 1)[1] == "grab the cup"


@pytest.mark.slow
def test_own_videos_to_a_verified_board_row(tmp_path, capsys):
    from h2r_bench.leaderboard.manifests import SCHEMA_FILE, default_board_dir, register_split
    from h2r_bench.leaderboard.signing import PUBLIC_KEY_FILE, new_key_pair
    from h2r_bench.leaderboard.verified import load_record

    inputs, pred, out = tmp_path / "inputs", tmp_path / "mine" / "predictions", tmp_path / "mine"
    assert main(["data", "clips", "sim-h2r/tiny", "--export", str(inputs)]) == 0
    ids = _my_model(inputs, pred)
    assert len(ids) == 4 and (inputs / "first_frame" / f"{ids[0]}.png").is_file()

    assert main(["eval", "--pred", str(pred), "--split", "sim-h2r/tiny", "--name", "my-model", "--no-progress",
                 "--url", "https://example.org/my-model", "--paper", "https://arxiv.org/abs/0000.00000",
                 "--params", "1.2B", "--notes", "one GPU, 20 steps", "--authors", "Ana, Ben"]) == 0
    printed = capsys.readouterr().out
    assert "submission.json" in printed and "leaderboard validate" in printed
    sub = json.loads((out / "submission.json").read_text())
    assert sub["method"] == {"name": "my-model", "description": "my-model", "url": "https://example.org/my-model",
                             "authors": ["Ana", "Ben"], "baseline": False, "paper": "https://arxiv.org/abs/0000.00000",
                             "params": "1.2B", "notes": "one GPU, 20 steps"}
    assert sub["metrics"]["mode"] == "h2r" and sub["metrics"]["run"]["tool"] == "h2r-bench eval"

    board = tmp_path / "board"
    (board / "submissions").mkdir(parents=True)
    shutil.copy(default_board_dir() / SCHEMA_FILE, board / SCHEMA_FILE)
    register_split("sim-h2r/tiny", board)
    private, public = new_key_pair()  # the maintainers' key pair, throw-away: its private half stays outside the board
    (board / PUBLIC_KEY_FILE).write_bytes(public)
    (tmp_path / "maintainer.pem").write_bytes(private)
    assert main(["leaderboard", "validate", "--board", str(board), str(out / "submission.json")]) == 0
    assert "self-reported" in capsys.readouterr().out
    entry = board / "submissions" / "my-model-20-steps__sim-h2r__tiny__h2r.json"
    assert main(["leaderboard", "verify", "--board", str(board), "--pred", str(pred), str(out / "submission.json"),
                 "--out", str(entry), "--name", "my-model-20-steps",  # the board's name for this entry
                 "--signing-key", str(tmp_path / "maintainer.pem")]) == 0
    assert "verified and signed (my-model-20-steps on sim-h2r/tiny" in capsys.readouterr().out
    assert set(load_record(board, entry)["predictions"]) == set(ids)
    assert main(["leaderboard", "build", "--board", str(board)]) == 0
    row = next(line for line in (board / "README.md").read_text().splitlines() if "my-model-20-steps" in line)
    assert row.startswith("| 1 |") and "verified" in row and "self-reported" not in row
    page = (board / "index.html").read_text()
    assert 'href="https://arxiv.org/abs/0000.00000"' in page and "1.2B" in page and "<svg" in page


REPO = Path(__file__).resolve().parents[1]


def test_limit_1_name_and_a_default_out_that_names_the_options(tmp_path, monkeypatch, capsys):
    """issue 22: one clip evaluates (FVD n/a with its reason, every other number computed); --name is the board's
    method name and names the default --out, which also carries a hash of the options that change the output."""
    from h2r_bench.models import model_class

    monkeypatch.chdir(tmp_path)
    assert main(["run", "--model", "ground-truth", "--model-arg", "alter=still", "--name", "still-probe",
                 "--limit", "1", "--no-progress"]) == 0
    assert "fvd" in capsys.readouterr().out
    tag = model_class("ground-truth").output_tag({"alter": "still"})
    out = tmp_path / "runs" / "sim-h2r_tiny" / f"still-probe-{tag}-h2r"
    metrics = json.loads((out / "metrics.json").read_text())
    fvd = metrics["aggregates"]["fvd"]
    assert fvd["value"] is None and fvd["reason"].startswith("FVD needs at least 2 clips") and "fvd" not in metrics
    for name in ("psnr", "ssim", "mse", "motion_similarity", "dynamic_degree", "trajectory_error_cm", "embodiment"):
        assert metrics["aggregates"][name]["value"] is not None, name
    sub = json.loads((out / "submission.json").read_text())
    assert sub["method"]["name"] == "still-probe" and sub["metrics"]["model"]["name"] == "ground-truth"
    assert json.loads((out / "run.json").read_text())["name"] == "still-probe"


def test_make_demo_succeeds_twice(tmp_path, monkeypatch):
    """issue 22: `make demo` again (same default --out) continues the finished run instead of refusing it."""
    demo = next(line for line in (REPO / "Makefile").read_text().splitlines() if "h2r-bench run" in line)
    argv = demo.split("#", 1)[0].split("h2r-bench", 1)[1].split()
    assert argv[:3] == ["run", "--model", "copy-human"]
    monkeypatch.chdir(tmp_path)
    for _ in range(2):
        assert main([*argv, "--limit", "1", "--no-progress"]) == 0
    assert (tmp_path / "runs" / "sim-h2r_tiny" / "copy-human-h2r" / "submission.json").is_file()


def _tree(root: Path) -> dict[str, float]:
    return {str(p.relative_to(root)): p.stat().st_mtime for p in root.rglob("*") if p.is_file()}


def test_submit_turns_a_folder_of_640x360_videos_into_an_executed_verified_row(tmp_path, monkeypatch, capsys):
    """issue 30: from an empty folder outside the checkout, one command: conformed once, evaluated, executed,
    verified and signed into ./leaderboard, nothing written anywhere else, and the page shows the row at once."""
    import cv2

    import h2r_bench
    from h2r_bench.dataset.loader import PairedClipDataset
    from h2r_bench.leaderboard.signing import PUBLIC_KEY_FILE, new_key_pair
    from h2r_bench.leaderboard.validate import validate_entry
    from h2r_bench.splits import resolve_split

    here = tmp_path / "work"
    here.mkdir()
    monkeypatch.chdir(here)
    monkeypatch.setenv("H2R_BENCH_CACHE", str(tmp_path / "cache"))  # caches are this test's too
    monkeypatch.setenv("HF_HUB_OFFLINE", "1")
    package = Path(h2r_bench.__file__).resolve().parents[1]
    before = _tree(package / "leaderboard")
    split = resolve_split("sim-h2r/tiny")
    dataset = PairedClipDataset(split.root)
    (here / "mine").mkdir()
    for cid in split.clip_ids:  # a hi2r 'model' that renders the reference at 640 x 360 (what a researcher's code writes)
        video = np.stack([cv2.resize(f, (640, 360), interpolation=cv2.INTER_LINEAR) for f in dataset.video(cid)])
        _write_mp4(here / "mine" / f"{cid}.mp4", video)
    assert main(["leaderboard", "init"]) == 0
    private, public = new_key_pair()
    (here / "leaderboard" / PUBLIC_KEY_FILE).write_bytes(public)
    key = tmp_path / "maintainers.pem"
    key.write_bytes(private)
    capsys.readouterr()
    assert main(["submit", "--pred", "mine", "--split", "sim-h2r/tiny", "--mode", "hi2r", "--name", "my-model",
                 "--resample", "--signing-key", str(key), "--no-progress"]) == 0
    out = capsys.readouterr().out
    entry = here / "leaderboard" / "submissions" / "my-model__sim-h2r__tiny__hi2r.json"
    assert f"the board's entry: {entry}" in out and "the board's record (signed)" in out
    conformed = here / "h2r-submit" / "my-model__sim-h2r__tiny__hi2r" / "predictions"
    assert f"conformed videos (used by every step below): {conformed}" in out
    assert sorted(p.name for p in conformed.iterdir()) == [f"{c}.mp4" for c in split.clip_ids]
    sub, facts = validate_entry(entry, board_dir=here / "leaderboard")
    assert facts.tier == "verified" and facts.exec_sr_verified
    rows = sub["metrics"]["per_clip"]
    assert all(r["exec_sr"] in (0.0, 100.0) and 0 <= r["exec_progress"] <= 100 for r in rows)
    assert sub["metrics"]["aggregates"]["exec_progress"]["value"] > 0  # the reference, rescaled: the task gets done
    assert "my-model" in (here / "leaderboard" / "README.md").read_text()
    assert _tree(package / "leaderboard") == before  # nothing written to the installed (or the repository's) board
    written = {p.relative_to(tmp_path).parts[0] for p in tmp_path.rglob("*") if p.is_file()}
    assert written <= {"work", "cache", "maintainers.pem"}
    # the page opens on this split with the row in the first screen
    from chromium_page import dump

    probe = here / "leaderboard" / "probe.html"
    probe.write_text((here / "leaderboard" / "index.html").read_text().replace("</body>", _ROW_BOX + "</body>"))
    html = dump(probe, "", tmp_path, (1280, 800))
    import re

    box = json.loads(re.search(r'data-row="([^"]*)"', html)[1].replace("&quot;", '"'))
    assert box["split"] == "sim-h2r/tiny" and 0 < box["bottom"] <= 800, box


_ROW_BOX = """<script>(function () {
  const p = Array.from(document.querySelectorAll("section[data-split]")).find(s => !s.hidden);
  const row = p.querySelector('tr[data-method="my-model"]').getBoundingClientRect();
  document.body.dataset.row = JSON.stringify({split: p.dataset.split, bottom: row.bottom});
})();</script>"""


def test_eval_execute_adds_exec_sr_and_progress_to_the_run(tmp_path, monkeypatch):
    """issue 30: `eval --execute` was refused, without a suggestion; the sim boards rank by exec SR first."""
    from h2r_bench.dataset.layout import HUMAN_KEY
    from h2r_bench.dataset.loader import PairedClipDataset
    from h2r_bench.leaderboard.validate import validate_entry
    from h2r_bench.splits import resolve_split

    monkeypatch.setenv("H2R_BENCH_CACHE", str(tmp_path / "cache"))
    split = resolve_split("sim-h2r/tiny")
    dataset = PairedClipDataset(split.root)
    pred = tmp_path / "mine" / "predictions"
    pred.mkdir(parents=True)
    for cid in split.clip_ids:
        _write_mp4(pred / f"{cid}.mp4", dataset.video(cid, key=HUMAN_KEY))
    assert main(["eval", "--pred", str(pred), "--split", "sim-h2r/tiny", "--name", "copy", "--execute",
                 "--no-progress"]) == 0
    metrics = json.loads((tmp_path / "mine" / "metrics.json").read_text())
    assert {"exec_sr", "exec_progress"} <= set(metrics["aggregates"])
    assert all({"exec_sr", "exec_progress"} <= set(row) for row in metrics["per_clip"])
    sub, _ = validate_entry(tmp_path / "mine" / "submission.json")
    assert sub["metrics"]["aggregates"]["exec_progress"]["value"] == metrics["aggregates"]["exec_progress"]["value"]
