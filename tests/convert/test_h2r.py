from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest
from synthetic_sources import read_barcode, write_h2r_episode

from h2r_bench.convert.h2r import convert_h2r, count_clips, episode_clips, find_episodes
from h2r_bench.dataset import layout
from h2r_bench.errors import SourceError, TooShortError
from h2r_bench.protocol import PROTOCOL


@pytest.fixture
def converted(h2r_source, tmp_path):
    out = tmp_path / "out"
    report = convert_h2r(h2r_source, out, num_test=2, seed=0, progress=False)
    return out, report


def test_lerobot_opens_converted_splits(converted):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    out, report = converted
    assert report.episodes == 6 and len(report.too_short) == 1 and "episode_3" in report.too_short[0]
    assert report.test_clips == 2 and report.train_clips + report.test_clips + report.dropped_for_leakage == 6
    for split in ("train", "test"):
        ds = LeRobotDataset(f"h2r-bench/h2r-{split}", root=out / split, video_backend="pyav")
        assert ds.meta.fps == 8
        for key in (layout.HUMAN_KEY, layout.ROBOT_KEY):
            assert tuple(ds.meta.features[key]["shape"]) == (224, 416, 3)
            assert ds.meta.features[key]["info"]["video.width"] == 416
        lengths = [ds.meta.episodes[i]["length"] for i in range(ds.meta.total_episodes)]
        assert lengths and all(n == 41 for n in lengths)
        item = ds[0]
        assert item[layout.HUMAN_KEY].shape == (3, 224, 416)
        assert item["task"] in {"grab cube, red cube", "push box"}
        assert item[layout.STATE_KEY].shape == (4,)  # end position (3) + gripper (1)


def test_no_episode_in_both_splits(converted):
    out, _ = converted
    episodes = {
        split: {(r["meta"]["category"], r["meta"]["episode"]) for r in layout.load_clips(out / split)}
        for split in ("train", "test")
    }
    assert episodes["train"] and episodes["test"]
    assert not episodes["train"] & episodes["test"]


def test_test_selection_is_deterministic(h2r_source, tmp_path):
    a = convert_h2r(h2r_source, tmp_path / "a", num_test=2, seed=7, progress=False)
    b = convert_h2r(h2r_source, tmp_path / "b", num_test=2, seed=7, progress=False)
    ids = lambda root: [r["clip_id"] for r in layout.load_clips(root / "test")]  # noqa: E731
    assert ids(tmp_path / "a") == ids(tmp_path / "b") and a.test_clips == b.test_clips


def test_blue_bgr_comes_out_blue_and_frames_are_nearest_in_time(h2r_source):
    from h2r_bench.dataset.loader import PairedClipDataset  # noqa: F401  (decoded path tested below)

    episode = next(e for e in find_episodes(h2r_source) if e.category == "grab_cube" and e.index == 0)
    clip = next(episode_clips(episode))
    # Bottom half of the human frames is pure blue in BGR (255, 0, 0): RGB (0, 0, 255).
    bottom = clip.human[:, 150:, :, :].reshape(-1, 3).mean(axis=0)
    assert bottom[2] > 250 and bottom[0] < 5 and bottom[1] < 5
    import h5py

    with h5py.File(episode.path) as f:
        ts = f["timestamp"][()] - f["timestamp"][0]
    expected = [int(np.argmin(np.abs(ts - k / 8))) for k in range(41)]
    assert [read_barcode(frame) for frame in clip.human] == expected


def test_decoded_split_keeps_colors_and_timing(converted):
    from h2r_bench.dataset.loader import PairedClipDataset

    out, _ = converted
    ds = PairedClipDataset(out / "train", with_labels=True)
    clip = ds.clip(next(i for i in ds.clip_ids if "ep2-c1" in i))  # second clip of the 11 s episode
    start = clip.meta["start_s"]
    start = Fraction(start).limit_denominator(1000)  # 179/30: exact arithmetic, so ties are real ties
    expected = [math.ceil((start + Fraction(k, 8)) * 30 - Fraction(1, 2)) for k in range(41)]  # ties: earlier
    assert [read_barcode(f) for f in clip.human] == expected
    assert clip.robot[:, 150:].reshape(-1, 3).mean(0)[0] > 240  # robot bottom: BGR red -> RGB red
    np.testing.assert_allclose(clip.state[:, 0], expected)  # end_position x = source frame index


def _bad(path, reason_part, tmp_path, h2r_source):
    out = tmp_path / "out"  # (a non-split folder at out/test is refused before the sources are read)
    with pytest.raises(SourceError) as err:
        convert_h2r(h2r_source, out, num_test=2, progress=False, overwrite=True)
    assert str(path) in str(err.value) and reason_part in str(err.value)
    assert not out.exists() or not any(p for p in out.iterdir() if not p.name.startswith("."))


def test_missing_key(h2r_source, tmp_path):
    path = write_h2r_episode(h2r_source / "grab_cup" / "cup" / "episode_0.hdf5", drop=("robot",))
    _bad(path, "missing key(s) /cam_data/robot_camera", tmp_path, h2r_source)


def test_zero_length_dataset(h2r_source, tmp_path):
    import h5py

    path = h2r_source / "grab_cup" / "cup" / "episode_0.hdf5"
    path.parent.mkdir(parents=True)
    with h5py.File(path, "w") as f:
        f.create_dataset("cam_data/human_camera", shape=(0, 240, 426, 3), dtype=np.uint8)
        f.create_dataset("cam_data/robot_camera", shape=(0, 240, 426, 3), dtype=np.uint8)
    _bad(path, "zero frames", tmp_path, h2r_source)


def test_mismatched_lengths(h2r_source, tmp_path):
    path = write_h2r_episode(h2r_source / "grab_cup" / "cup" / "episode_0.hdf5", robot_frames=150)
    _bad(path, "human camera has 160 frames but robot camera has 150", tmp_path, h2r_source)


def test_corrupt_hdf5(h2r_source, tmp_path):
    path = h2r_source / "grab_cup" / "cup" / "episode_0.hdf5"
    path.parent.mkdir(parents=True)
    path.write_bytes(b"\x89HDF\r\n\x1a\n" + b"garbage" * 100)
    _bad(path, "cannot be opened as HDF5", tmp_path, h2r_source)


def test_too_short_is_an_error_for_one_episode(h2r_source):
    short = next(e for e in find_episodes(h2r_source) if e.index == 3)
    with pytest.raises(TooShortError, match=r"episode_3.hdf5: lasts 1.97 s \(60 frames\), a clip needs 5.00 s"):
        count_clips(short, PROTOCOL)


def test_all_too_short_is_an_error(tmp_path):
    src = tmp_path / "src"
    write_h2r_episode(src / "roll" / "dough" / "episode_0.hdf5", num_frames=40)
    with pytest.raises(SourceError, match="none of the 1 episodes is long enough"):
        convert_h2r(src, tmp_path / "out", num_test=1, progress=False)
