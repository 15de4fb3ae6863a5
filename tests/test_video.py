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


def _bomb(path, frames: int = 240, width: int = 1920, height: int = 1080) -> None:
    """A few KB of H.264 that decode to frames x width x height x 3 bytes (1.5 GB for the defaults)."""
    import av

    black = av.VideoFrame.from_ndarray(np.zeros((height, width, 3), np.uint8), format="rgb24")
    with av.open(str(path), mode="w", format="mp4") as container:
        stream = container.add_stream("libx264", rate=8)
        stream.width, stream.height, stream.pix_fmt = width, height, "yuv420p"
        stream.options = {"preset": "ultrafast", "crf": "51"}
        for _ in range(frames):
            container.mux(stream.encode(black))
        container.mux(stream.encode())


def test_a_decompression_bomb_is_refused_before_decoding(tmp_path):
    """issue 23: read_video, `--resample` and the env's plan path probe frames x W x H first; peak stays small."""
    import subprocess
    import sys
    import textwrap

    bomb = tmp_path / "bomb.mp4"
    _bomb(bomb)
    assert bomb.stat().st_size < 200_000 and probe_video(bomb).num_frames == 240
    script = textwrap.dedent(f"""
        import numpy as np
        from h2r_bench.errors import VideoError, EnvOptionError
        from h2r_bench.video import read_video
        from h2r_bench.predictions import load_prediction
        try:
            read_video({str(bomb)!r})
        except VideoError as err:
            print("read:", err.reason)
        try:
            load_prediction({str(tmp_path)!r}, "bomb", resample=True)
        except VideoError as err:
            print("resample:", err.reason)
        import gymnasium, h2r_bench
        env = gymnasium.make("H2R-Kitchen-v0")
        try:
            env.reset(options={{"clip_id": "sim-h2r-tiny-000000", "plan": {str(bomb)!r}}})
        except EnvOptionError as err:
            print("plan:", err)
        hwm = next(int(l.split()[1]) for l in open("/proc/self/status") if l.startswith("VmHWM:"))
        print("peak_mb", hwm // 1024)
    """)
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300)
    lines = dict(line.split(" ", 1) for line in done.stdout.splitlines())
    assert "over the limit of 1.00 GiB; refused before decoding" in lines["read:"], done.stdout + done.stderr
    assert "240 frames of 1920x1080" in lines["resample:"]
    assert "over the limit of 10.9 MiB" in lines["plan:"]
    assert int(lines["peak_mb"]) < 600, lines  # was 2.97 GB


def test_a_stream_that_outgrows_its_limit_stops_decoding(tmp_path):
    """A limit below what the frames decode to stops decoding (a container may understate its frames)."""
    _bomb(tmp_path / "small.mp4", frames=12, width=64, height=48)
    with pytest.raises(VideoError, match="refused before decoding"):
        read_video(tmp_path / "small.mp4", max_bytes=11 * 64 * 48 * 3)
    frames, _ = read_video(tmp_path / "small.mp4", max_bytes=12 * 64 * 48 * 3)
    assert frames.shape == (12, 48, 64, 3)


def test_a_corrupt_prediction_prints_the_clean_error_only(tmp_path):
    """issue 30: `eval` on mp4s without a moov atom printed FFmpeg's raw "ERROR moov atom not found" above its own
    error, which already quotes it; every line that names the moov atom is now a line of the error."""
    import subprocess
    import sys

    pred = tmp_path / "pred"
    pred.mkdir()
    for i in range(4):
        (pred / f"sim-h2r-tiny-{i:06d}.mp4").write_bytes(b"\x00\x00\x00\x18ftypisom" + bytes(200))
    done = subprocess.run([sys.executable, "-m", "h2r_bench.cli", "eval", "--pred", str(pred), "--split", "sim-h2r/tiny",
                           "--out", str(tmp_path / "out")], capture_output=True, text=True, timeout=300)
    assert done.returncode == 2, done.stderr[-2000:]
    moov = [line for line in done.stderr.splitlines() if "moov atom" in line]
    assert len(moov) == 4 and all("cannot be opened as a video" in line for line in moov), done.stderr[-2000:]
    assert done.stderr.startswith("h2r-bench eval: error"), done.stderr[:500]
