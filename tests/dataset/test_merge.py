"""`h2r-bench data merge`: the per-rank shards of a sharded synth run become one split."""

import dataclasses
import json

import numpy as np
import pytest

from h2r_bench.cli.main import main
from h2r_bench.dataset import layout
from h2r_bench.dataset.loader import PairedClipDataset
from h2r_bench.dataset.merge import find_shards, merge_shards, shard_name
from h2r_bench.dataset.writer import write_paired_dataset
from h2r_bench.errors import DatasetError
from h2r_bench.splits import resolve_split

NUM = 3  # sim-h2r/tiny clips spread over 2 ranks the way synth does (rank r: sources r, r + 2, ...)


def tiny_clips(num, labels):
    """sim-h2r/tiny clips as synth writes them (videos + extras) or with the sim's per-frame labels too."""
    ds = PairedClipDataset(resolve_split("sim-h2r/tiny").root, with_labels=True)
    out = []
    for clip_id in ds.clip_ids[:num]:
        clip = ds.clip(clip_id)
        clip.meta = {**clip.meta, "source": "synth"}
        if not labels:
            clip.state = clip.action = clip.hand_keypoints = None
        out.append(clip)
    return out


@pytest.fixture(scope="module")
def clips():
    return tiny_clips(NUM, labels=False)


def write_shards(root, clips, world=2, ids=None):
    for rank in range(world):
        mine = clips[rank::world]
        if ids is not None:  # copies: the module's clips stay as they are
            mine = [dataclasses.replace(c, clip_id=new) for c, new in zip(mine, ids[rank::world], strict=True)]
        out = shard_name(root, rank, world)
        write_paired_dataset(out, mine, f"h2r-bench/{out.name}", split=out.name, source="synth", progress=False,
                             extra_info={"pipeline": {"hands": "gt"}, "rank": rank, "world_size": world})


@pytest.fixture(scope="module")
def merged(clips, tmp_path_factory):
    root = tmp_path_factory.mktemp("synth") / "paired"
    write_shards(root, clips)
    assert main(["data", "merge", "--out", str(root)]) == 0
    return root


def test_merge_keeps_clips_frames_and_order(merged, clips):
    ds = PairedClipDataset(merged, with_labels=True)
    assert ds.clip_ids == [c.clip_id for c in clips]  # the sources' order, as one process writes it
    shards = {r: PairedClipDataset(shard_name(merged, r, 2), with_labels=True) for r in (0, 1)}
    for i, clip_id in enumerate(ds.clip_ids):
        got, want = ds.clip(clip_id), shards[i % 2].clip(clip_id)
        np.testing.assert_array_equal(got.human, want.human)  # copied, not re-encoded
        np.testing.assert_array_equal(got.robot, want.robot)
        assert got.task == want.task and got.meta == want.meta
        assert sorted(got.extras) == sorted(want.extras) and all(np.array_equal(got.extras[k], want.extras[k]) for k in got.extras)
    info = layout.load_info(merged)
    assert info.num_clips == NUM and "rank" not in info.extra and info.extra["merged_from"]["world_size"] == 2
    assert info.extra["pipeline"] == {"hands": "gt"} and info.source == "synth"
    assert info.extra["merged_from"]["by"].startswith("lerobot aggregate_datasets")
    assert all(shard_name(merged, r, 2).is_dir() for r in (0, 1))  # shards left as they were


def test_merged_split_loads_in_lerobot_and_verifies(merged, monkeypatch, capsys):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    monkeypatch.setenv("HF_HUB_OFFLINE", "1")
    ds = LeRobotDataset("h2r-bench/paired", root=merged, video_backend="pyav")
    assert ds.num_episodes == NUM and ds.num_frames == NUM * 41
    rows = layout.load_clips(merged)
    for row in rows:  # every clips.jsonl row points at its own episode
        assert ds[row["episode_index"] * 41 + 7]["clip_id"] == row["clip_id"]
    assert main(["data", "info", str(merged), "--verify", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["verified"] is True


def test_eval_accepts_merged(merged, tmp_path):
    from h2r_bench.video import write_video

    pred = tmp_path / "pred"
    pred.mkdir()
    ds = PairedClipDataset(merged)
    for clip_id in ds.clip_ids:
        write_video(pred / f"{clip_id}.mp4", ds.video(clip_id), fps=8)
    assert main(["eval", "--pred", str(pred), "--split", str(merged), "--out", str(tmp_path / "eval")]) == 0
    assert json.loads((tmp_path / "eval" / "metrics.json").read_text())["num_clips"] == NUM


def test_refuses_incomplete_or_clashing_shards(clips, tmp_path):
    import shutil

    root = tmp_path / "paired"
    write_shards(root, clips[:2], ids=["a", "b"])
    shutil.rmtree(shard_name(root, 1, 2))
    with pytest.raises(DatasetError, match=r"shard\(s\) of rank 1 missing for a world of 2"):
        merge_shards(root)
    assert not root.exists()

    clash = tmp_path / "clash"
    write_shards(clash, clips[:2], ids=["same", "same"])
    with pytest.raises(DatasetError, match=r"clip id same is in both clash.shard-0-of-2 and clash.shard-1-of-2"):
        merge_shards(clash)
    assert not clash.exists() and not list(tmp_path.glob(".clash.tmp-*"))

    shutil.copytree(shard_name(clash, 0, 2), tmp_path / "clash.shard-0-of-3")
    with pytest.raises(DatasetError, match="several world sizes"):
        find_shards(clash)
    with pytest.raises(DatasetError, match="no shards"):
        find_shards(tmp_path / "nothing")
    assert main(["data", "merge", "--out", str(root)]) == 2  # one line, exit 2


def test_labels_of_two_plus_dims_are_rewritten(tmp_path):
    """lerobot 0.6.1's aggregate cannot merge (2, 21, 3) keypoints: re-written through the writer, labels kept."""
    clips = tiny_clips(2, labels=True)
    root = tmp_path / "labelled"
    write_shards(root, clips)
    report = merge_shards(root, progress=False)
    ds = PairedClipDataset(root, with_labels=True)
    assert report.clips == 2 and ds.clip_ids == [c.clip_id for c in clips]
    assert "re-encoded" in layout.load_info(root).extra["merged_from"]["by"]
    for clip in clips:
        got = ds.clip(clip.clip_id)
        np.testing.assert_array_equal(got.state, clip.state)
        np.testing.assert_array_equal(got.hand_keypoints, clip.hand_keypoints)
        assert np.abs(got.robot.astype(int) - clip.robot.astype(int)).mean() < 3  # one more encode


def test_remove_shards_only_when_asked(clips, tmp_path, capsys):
    from h2r_bench.baselines.masquerade.synth import write_review

    root = tmp_path / "done"
    write_shards(root, clips[:2])
    for rank in (0, 1):  # synth's QC folder per rank: a sheet and a review row per clip
        qc = tmp_path / f"done.shard-{rank}-of-2.qc"
        qc.mkdir()
        (qc / f"{clips[rank].clip_id}.png").write_bytes(b"png")
        write_review(qc, [{"clip_id": clips[rank].clip_id, "accept": bool(rank), "sheet": f"{clips[rank].clip_id}.png"}])
    assert main(["data", "merge", "--out", str(root), "--remove-shards"]) == 0
    assert "shards removed" in capsys.readouterr().out
    review = json.loads((tmp_path / "done.qc" / "review.json").read_text())
    assert [(r["clip_id"], r["accept"]) for r in review["clips"]] == [(clips[0].clip_id, False), (clips[1].clip_id, True)]
    assert (tmp_path / "done.qc" / f"{clips[1].clip_id}.png").read_bytes() == b"png"
    assert PairedClipDataset(root).clip_ids == [c.clip_id for c in clips[:2]]
    assert not list(tmp_path.glob("done.shard-*-of-2")) and (tmp_path / "done.shard-0-of-2.qc").is_dir()
    assert main(["data", "merge", "--out", str(root)]) == 2  # ROOT exists now: refused without --overwrite


def test_folders_that_only_look_like_shards_are_not_merged(clips, tmp_path, capsys):
    """Two unrelated splits named R.shard-0-of-2 / R.shard-1-of-2 with no rank / world-size record (issue 23)."""
    root = tmp_path / "m" / "R"
    for rank in (0, 1):
        out = shard_name(root, rank, 2)
        write_paired_dataset(out, clips[rank::2][:1], f"h2r-bench/{out.name}", split=out.name, source="synth",
                             progress=False)
    with pytest.raises(DatasetError, match="records no rank / world_size"):
        merge_shards(root)
    assert main(["data", "merge", "--out", str(root)]) == 2
    assert not root.exists()


def test_merge_never_writes_over_a_qc_folder_it_did_not_make(clips, tmp_path, capsys):
    from h2r_bench.baselines.masquerade.synth import write_review

    root = tmp_path / "done"
    write_shards(root, clips[:2])
    for rank in (0, 1):
        qc = tmp_path / f"done.shard-{rank}-of-2.qc"
        qc.mkdir()
        write_review(qc, [{"clip_id": clips[rank].clip_id, "accept": True, "sheet": "none.png"}])
    mine = tmp_path / "done.qc"
    mine.mkdir()
    (mine / "review.json").write_text('{"my": "notes"}')
    assert main(["data", "merge", "--out", str(root), "--overwrite"]) == 2
    assert "not a synth QC folder" in capsys.readouterr().err
    assert (mine / "review.json").read_text() == '{"my": "notes"}' and not root.exists()
