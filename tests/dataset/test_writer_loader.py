import numpy as np
import pytest
import torch

from h2r_bench.dataset import PairedClip, layout
from h2r_bench.dataset.loader import PairedClipDataset, PairedClipLoader
from h2r_bench.dataset.writer import write_paired_dataset
from h2r_bench.errors import DatasetError
from h2r_bench.splits import resolve_split


def make_clip(i: int, **kw) -> PairedClip:
    human = np.zeros((41, 224, 416, 3), np.uint8)
    human[..., 1] = (np.arange(41) * 6)[:, None, None]
    robot = np.full((41, 224, 416, 3), (40 * i) % 250, np.uint8)
    return PairedClip(
        f"clip-{i}", f"task {i % 2}", human, robot,
        state=np.tile(np.arange(8, dtype=np.float32), (41, 1)) + i,
        hand_keypoints=np.full((41, 2, 21, 3), i, np.float32),
        meta={"seed": i}, extras={"mask": np.ones((41, 8, 8), bool)}, **kw,
    )


@pytest.fixture(scope="module")
def root(tmp_path_factory):
    return write_paired_dataset(tmp_path_factory.mktemp("ds") / "split", (make_clip(i) for i in range(5)),
                                "h2r-bench/unit", split="unit/all", progress=False)


def test_roundtrip_with_labels(root):
    ds = PairedClipDataset(root, with_labels=True)
    assert ds.clip_ids == [f"clip-{i}" for i in range(5)]
    clip = ds.clip("clip-3")
    assert clip.human.shape == (41, 224, 416, 3)
    assert np.abs(clip.human[:, 100, 200, 1].astype(int) - np.arange(41) * 6).max() <= 3
    assert np.abs(clip.robot.astype(int) - 120).max() <= 3
    np.testing.assert_array_equal(clip.state[0], np.arange(8) + 3)
    assert clip.hand_keypoints.shape == (41, 2, 21, 3) and clip.hand_keypoints[0, 0, 0, 0] == 3
    assert clip.meta == {"seed": 3} and clip.extras["mask"].shape == (41, 8, 8)


def test_loader_batches_shards_and_float(root):
    loader = PairedClipLoader(root, batch_size=2)
    batches = list(loader)
    assert len(loader) == 3 and [len(b) for b in batches] == [2, 2, 1]
    assert batches[0].human.dtype == torch.uint8 and batches[0].human.shape == (2, 41, 224, 416, 3)
    assert torch.equal(batches[0].first_robot_frame, batches[0].robot[:, 0])
    shards = [PairedClipLoader(root, world_size=2, rank=r).clip_ids for r in (0, 1)]
    assert sorted(shards[0] + shards[1]) == sorted(loader.clip_ids) and not set(shards[0]) & set(shards[1])
    f = next(iter(PairedClipLoader(root, dtype=torch.float32)))
    assert f.human.dtype == torch.float32 and 0 <= f.human.min() and f.human.max() <= 1


def test_lerobot_reads_it_offline(root, monkeypatch):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    monkeypatch.setenv("HF_HUB_OFFLINE", "1")
    ds = LeRobotDataset("h2r-bench/unit", root=root, video_backend="pyav")
    assert ds.num_episodes == 5 and ds.fps == 8
    item = ds[41 * 2 + 5]
    assert item["clip_id"] == "clip-2" and item["task"] == "task 0"


def test_manifest_and_tamper_detection(root, tmp_path):
    split = resolve_split(root)
    assert split.name == "unit/all" and split.clip_ids == [f"clip-{i}" for i in range(5)]
    assert split.manifest_hash.startswith("sha256:") and len(split.manifest_hash) == 71
    split.verify()
    import shutil

    copy = shutil.copytree(root, tmp_path / "copy")
    video = next((copy / "videos").rglob("*.mp4"))
    video.write_bytes(video.read_bytes()[:-10] + b"0123456789")
    with pytest.raises(Exception, match="sha256 differs"):
        resolve_split(copy).verify()


def test_failed_write_leaves_existing_split_untouched(root, tmp_path):
    target = write_paired_dataset(tmp_path / "keep", (make_clip(i) for i in range(2)), "h2r-bench/keep", progress=False)
    before = layout.load_manifest(target)["manifest_hash"]

    def broken():
        yield make_clip(0)
        raise RuntimeError("source died")

    with pytest.raises(RuntimeError, match="source died"):
        write_paired_dataset(target, broken(), "h2r-bench/keep", progress=False, overwrite=True)
    assert layout.load_manifest(target)["manifest_hash"] == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["keep"]  # no temporary folder left behind
    with pytest.raises(DatasetError, match="already exists"):
        write_paired_dataset(target, [make_clip(0)], "h2r-bench/keep", progress=False)


def test_bad_clips_are_rejected(tmp_path):
    short = make_clip(0)
    short.robot = short.robot[:40]
    with pytest.raises(ValueError, match="clip clip-0: robot video must be"):
        write_paired_dataset(tmp_path / "x", [short], "h2r-bench/x", progress=False)
    with pytest.raises(ValueError, match="not allowed"):
        write_paired_dataset(tmp_path / "y", [PairedClip("../evil", "t", short.human, short.human)], "h2r-bench/y", progress=False)
    with pytest.raises(ValueError, match="appears twice"):
        write_paired_dataset(tmp_path / "z", [make_clip(1), make_clip(1)], "h2r-bench/z", progress=False)
    assert not list(tmp_path.iterdir())


def test_a_clip_read_again_after_others_gives_the_same_frames():
    """Reading the first clip of a file again (a seek back to 0) once the reader has moved on (a regression: it
    decoded 0 frames because no seek was made for a range starting at 0)."""
    from h2r_bench.dataset.loader import PairedClipDataset

    ds = PairedClipDataset("h2r_bench/data/sim-h2r/tiny")
    first, second = ds.clip_ids[:2]
    a = ds.clip(first)
    again, _, once_more = ds.clip(first), ds.clip(second), ds.clip(first)
    for clip in (again, once_more):
        assert np.array_equal(clip.robot, a.robot) and np.array_equal(clip.human, a.human)


def test_a_frame_the_encoder_wrote_wrong_is_refused(tmp_path):
    """The coded-frame check compares every decoded frame with the frame given to the encoder (issue 23, item 24)."""
    from h2r_bench.dataset.coded import CodedFrameCheck
    from h2r_bench.synthetic import moving_shapes
    from h2r_bench.video import write_video

    given = moving_shapes(0)
    coded = given.copy()
    coded[23, 32:96, 32:96] = 255 - given[23, 32:96, 32:96]  # a block the encoder got wrong
    rows = [{"clip_id": "c", "videos": {"observation.images.human": {"file": "v.mp4", "from_timestamp": 0.0}}}]
    for video, fails in ((given, False), (coded, True)):
        write_video(tmp_path / "v.mp4", video, fps=8)
        check = CodedFrameCheck(tmp_path, "split", ("observation.images.human",), 41)
        for frame in given:
            check.add("observation.images.human", frame)
        try:
            if fails:
                with pytest.raises(DatasetError, match="clip c frame 23 .* was coded wrong"):
                    check.check(tmp_path, rows)
            else:
                check.check(tmp_path, rows)
        finally:
            check.close()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["v.mp4"]


def test_loader_takes_a_split_name_and_a_bad_one_leaves_no_del_noise(capfd):
    """issue 22: PairedClipLoader("sim-h2r/tiny") as every command takes it; a typo is one error, nothing more."""
    import gc

    from h2r_bench.errors import SplitNotFoundError

    batch = next(iter(PairedClipLoader("sim-h2r/tiny", batch_size=2)))
    assert batch.clip_ids == resolve_split("sim-h2r/tiny").clip_ids[:2] and batch.human.shape[0] == 2
    assert PairedClipDataset("sim-h2r/tiny").root == resolve_split("sim-h2r/tiny").root
    with pytest.raises(SplitNotFoundError, match="Did you mean sim-h2r/tiny"):
        PairedClipLoader("sim-h2r/tinny")
    gc.collect()
    assert "Exception ignored" not in capfd.readouterr().err


def test_a_write_prints_no_encoder_banner_or_bars_and_restores_the_environment(tmp_path):
    """issue 30: SVT_LOG and HF datasets' progress bars are set only while the writer runs (they used to be set at
    import, for the host program too); no ``Svt[info]`` banner and no ``Map:`` bar reach the terminal."""
    import os
    import subprocess
    import sys

    code = (
        "import os, numpy as np\n"
        "from h2r_bench.dataset import PairedClip\n"
        "from h2r_bench.dataset.writer import write_paired_dataset\n"
        "keys = ('SVT_LOG', 'HF_DATASETS_DISABLE_PROGRESS_BARS', 'HF_HUB_OFFLINE')\n"
        "video = np.zeros((41, 224, 416, 3), np.uint8)\n"
        f"write_paired_dataset({str(tmp_path / 'split')!r}, [PairedClip('clip-0', 't', video, video)], 'h2r-bench/q',"
        " progress=False)\n"
        "assert not [k for k in keys if k in os.environ], [k for k in keys if k in os.environ]\n"
        "print('ok')\n"
    )
    env = {k: v for k, v in os.environ.items() if k not in ("SVT_LOG", "HF_DATASETS_DISABLE_PROGRESS_BARS",
                                                            "HF_HUB_OFFLINE")}
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=600)
    assert done.returncode == 0 and done.stdout.strip() == "ok", done.stderr[-2000:]
    assert "Svt[" not in done.stderr and "Map:" not in done.stderr, done.stderr[-2000:]
