import numpy as np
import pytest

from h2r_bench.errors import VideoError
from h2r_bench.video import probe_video, read_video, write_video


@pytest.fixture
def clip():
    rng = np.random.default_rng(0)
    return rng.integers(0, 256, (12, 64, 96, 3), dtype=np.uint8)


def test_lossless_roundtrip(tmp_path, clip):
    path = write_video(tmp_path / "a.mp4", clip, fps=8)
    frames, ts = read_video(path)
    assert np.array_equal(frames, clip)
    np.testing.assert_allclose(ts, np.arange(12) / 8)
    info = probe_video(path)
    assert (info.num_frames, info.fps, info.width, info.height) == (12, 8.0, 96, 64)
    assert not list(tmp_path.glob(".*tmp*"))


def test_corrupt_file_names_the_file(tmp_path):
    path = tmp_path / "corrupt.mp4"
    path.write_bytes(np.random.default_rng(1).bytes(5000))
    with pytest.raises(VideoError, match="corrupt.mp4: cannot be opened as a video"):
        read_video(path)


def test_truncated_file_is_an_error_not_a_short_clip(tmp_path, clip):
    path = write_video(tmp_path / "full.mp4", clip, fps=8)
    data = path.read_bytes()
    cut = tmp_path / "cut.mp4"
    cut.write_bytes(data[: len(data) // 2])
    with pytest.raises(VideoError, match="cut.mp4: (truncated|decoded no frames|cannot be opened|decoding failed)"):
        read_video(cut)


def test_empty_and_missing(tmp_path):
    (tmp_path / "empty.mp4").touch()
    with pytest.raises(VideoError, match="empty.mp4: file is empty"):
        read_video(tmp_path / "empty.mp4")
    with pytest.raises(VideoError, match="nope.mp4: no such file"):
        read_video(tmp_path / "nope.mp4")


def test_write_keeps_old_file_when_encoding_fails(tmp_path, clip):
    path = write_video(tmp_path / "keep.mp4", clip, fps=8)
    before = path.read_bytes()
    with pytest.raises(ValueError):
        write_video(path, clip.astype(np.float32), fps=8)
    assert path.read_bytes() == before
