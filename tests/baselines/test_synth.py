"""`h2r-bench synth` on a folder of sim human videos: a paired split LeRobot loads and `eval` accepts."""

import json

import numpy as np
import pytest

from h2r_bench.cli.main import main
from h2r_bench.dataset.loader import PairedClipDataset
from h2r_bench.splits import resolve_split
from h2r_bench.video import write_video


@pytest.fixture(scope="module")
def human_folder(tmp_path_factory):
    """The human videos of two sim-h2r/tiny clips as mp4 files, captions and the split's cam.json."""
    from h2r_bench.calibration import clip_calibration

    folder = tmp_path_factory.mktemp("human")
    ds = PairedClipDataset(resolve_split("sim-h2r/tiny").root)
    for clip_id in ds.clip_ids[:2]:
        clip = ds.clip(clip_id)
        write_video(folder / f"{clip_id}.mp4", clip.human, fps=8)
        (folder / f"{clip_id}.txt").write_text(clip.task)
    calib = clip_calibration(clip.meta, clip.extras)  # fixed camera: one pose serves the folder
    calib.camera_to_world = calib.camera_to_world[:1]
    (folder.parent / "cam.json").write_text(json.dumps(calib.to_dict()))
    return folder


@pytest.mark.slow
def test_synth_folder_then_accept(human_folder, tmp_path, capsys):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    out, cam = tmp_path / "paired", human_folder.parent / "cam.json"
    assert main(["synth", "--human", str(human_folder), "--camera", str(cam), "--out", str(out)]) == 0
    review = json.loads((tmp_path / "paired.qc" / "review.json").read_text())
    ids = [r["clip_id"] for r in review["clips"]]
    assert ids == ["sim-h2r-tiny-000000", "sim-h2r-tiny-000001"]
    assert all((tmp_path / "paired.qc" / r["sheet"]).is_file() for r in review["clips"])
    ds = LeRobotDataset("h2r-bench/paired", root=out)  # lerobot reads it offline
    assert ds.num_episodes == 2 and "observation.images.robot" in ds.meta.video_keys
    clip = PairedClipDataset(out).clip(ids[0])
    assert not np.array_equal(clip.human, clip.robot) and clip.meta["calibration"]["source"] == "sim recipe"
    assert clip.task == "pick up the cube and place it on the plate"

    # eval accepts the split (here: the synthesized robot videos as predictions of themselves)
    pred = tmp_path / "pred"
    pred.mkdir()
    for clip_id in ids:
        write_video(pred / f"{clip_id}.mp4", PairedClipDataset(out).video(clip_id), fps=8)
    assert main(["eval", "--pred", str(pred), "--split", str(out), "--out", str(tmp_path / "eval")]) == 0
    metrics = json.loads((tmp_path / "eval" / "metrics.json").read_text())
    assert metrics["num_clips"] == 2 and metrics["aggregates"]["psnr"]["value"] > 40

    # --accept keeps exactly the listed clips
    review["clips"][0]["accept"], review["clips"][1]["accept"] = False, True
    (tmp_path / "edited.json").write_text(json.dumps(review))
    assert main(["synth", "--human", str(human_folder), "--camera", str(cam), "--out", str(tmp_path / "kept"),
                 "--accept", str(tmp_path / "edited.json")]) == 0
    assert PairedClipDataset(tmp_path / "kept").clip_ids == ["sim-h2r-tiny-000001"]
    (tmp_path / "bad.json").write_text(json.dumps(["no-such-clip"]))
    assert main(["synth", "--human", str(human_folder), "--out", str(tmp_path / "x"), "--accept", str(tmp_path / "bad.json")]) == 2
    assert "no-such-clip" in capsys.readouterr().err and not (tmp_path / "x").exists()


def test_synth_shards_then_merge(tmp_path, monkeypatch, capsys):
    """Two torchrun ranks (RANK / WORLD_SIZE) write their shards; `data merge` makes the split one process writes."""
    out = tmp_path / "paired"
    monkeypatch.setenv("WORLD_SIZE", "2")
    for rank in (0, 1):
        monkeypatch.setenv("RANK", str(rank))
        assert main(["synth", "--split", "sim-h2r/tiny", "--gt-pose", "--limit", "3", "--out", str(out)]) == 0
    assert "h2r-bench data merge --out" in capsys.readouterr().out
    shards = [PairedClipDataset(tmp_path / f"paired.shard-{r}-of-2") for r in (0, 1)]
    assert [len(s.clip_ids) for s in shards] == [2, 1] and not out.exists()
    assert main(["data", "merge", "--out", str(out)]) == 0
    merged = PairedClipDataset(out)
    tiny = PairedClipDataset(resolve_split("sim-h2r/tiny").root).clip_ids[:3]
    assert merged.clip_ids == tiny  # the sources' order
    for i, clip_id in enumerate(tiny):
        np.testing.assert_array_equal(merged.video(clip_id), shards[i % 2].video(clip_id))
    review = json.loads((tmp_path / "paired.qc" / "review.json").read_text())
    assert [r["clip_id"] for r in review["clips"]] == tiny
    assert main(["data", "info", str(out), "--verify"]) == 0


def test_synth_never_writes_over_its_own_input_split(tmp_path, capsys):
    import shutil

    copy = tmp_path / "tinycopy"
    shutil.copytree(resolve_split("sim-h2r/tiny").root, copy)
    before = sorted((p.relative_to(copy), p.stat().st_size) for p in copy.rglob("*") if p.is_file())
    assert main(["synth", "--split", str(copy), "--gt-pose", "--out", str(copy), "--overwrite"]) == 2
    assert "holds an input" in capsys.readouterr().err
    assert sorted((p.relative_to(copy), p.stat().st_size) for p in copy.rglob("*") if p.is_file()) == before


def test_accept_replaces_the_first_run_and_keeps_the_edited_review(tmp_path, capsys):
    """The documented two-step flow: the same --out, no --overwrite; the reviewer's file stays as edited."""
    out = tmp_path / "syn"
    assert main(["synth", "--split", "sim-h2r/tiny", "--gt-pose", "--limit", "2", "--out", str(out)]) == 0
    review_path = tmp_path / "syn.qc" / "review.json"
    review = json.loads(review_path.read_text())
    review["clips"][0]["accept"], review["clips"][1]["accept"] = False, True
    review["clips"][0]["note"] = "arm clips through the table"
    review_path.write_text(json.dumps(review, indent=1))
    edited = review_path.read_bytes()
    assert main(["synth", "--split", "sim-h2r/tiny", "--gt-pose", "--out", str(out), "--accept", str(review_path)]) == 0
    assert PairedClipDataset(out).clip_ids == [review["clips"][1]["clip_id"]]
    assert review_path.read_bytes() == edited  # rows and notes kept
    accepted = json.loads((tmp_path / "syn.qc" / "review.accepted.json").read_text())
    assert [r["clip_id"] for r in accepted["clips"]] == [review["clips"][1]["clip_id"]]
    # a folder that is not that synth split is still never replaced without --overwrite
    other = tmp_path / "mine"
    other.mkdir()
    (other / "notes.txt").write_text("keep")
    assert main(["synth", "--split", "sim-h2r/tiny", "--gt-pose", "--out", str(other), "--accept", str(review_path)]) == 2
    assert (other / "notes.txt").read_text() == "keep"
