import numpy as np
import pytest
from synthetic_sources import barcode_frame, read_barcode

from h2r_bench.convert.folders import folder_clips, pair_files
from h2r_bench.dataset.writer import write_paired_dataset
from h2r_bench.errors import SourceError, VideoError
from h2r_bench.video import write_video


@pytest.fixture
def folders(tmp_path):
    human, robot, first = tmp_path / "human", tmp_path / "robot", tmp_path / "first"
    for d in (human, robot, first):
        d.mkdir()
    for n in range(2):
        frames = np.stack([barcode_frame(i, color=(0, 0, 255)) for i in range(130)])  # RGB blue bottom, 24 fps
        write_video(human / f"{n:03d}.mp4", frames, fps=24)
        write_video(robot / f"{n:03d}.mp4", frames, fps=24)
        (robot / f"{n:03d}.txt").write_text(f"put the cup down {n}\n")
        import cv2

        cv2.imwrite(str(first / f"{n:03d}.png"), barcode_frame(200 + n, color=(255, 0, 0)))  # BGR blue
    return human, robot, first


def test_folder_pairs(folders):
    clips = list(folder_clips(*folders, prefix="demo"))
    assert [c.clip_id for c in clips] == ["demo-000", "demo-001"]
    assert clips[1].task == "put the cup down 1"
    assert [read_barcode(f) for f in clips[0].human] == [3 * k for k in range(41)]  # 24 fps -> 8 fps
    assert read_barcode(clips[1].extras["first_frame"]) == 201
    assert clips[0].extras["first_frame"][200, 10, 2] > 240  # the PNG's blue stays blue


def test_mismatched_counts_and_bad_video(folders, tmp_path):
    human, robot, first = folders
    (robot / "002.mp4").write_bytes(b"not a video")
    with pytest.raises(SourceError, match="robot/002.mp4: no human video with the stem '002'"):
        pair_files(human, robot)
    (human / "002.mp4").write_bytes(b"not a video")
    out = tmp_path / "out"
    with pytest.raises(VideoError, match=r"002.mp4: cannot be opened as a video"):
        write_paired_dataset(out, folder_clips(human, robot), "h2r-bench/out", progress=False)
    assert not out.exists() and not list(tmp_path.glob(".out*"))
