"""`data convert epic` on a tiny fixture in the EPIC-KITCHENS-100 layout, generated here."""

import json

import numpy as np
import pytest
from synthetic_sources import barcode_frame, read_barcode

from h2r_bench.convert.epic import convert_epic, parse_timestamp
from h2r_bench.errors import SourceError
from h2r_bench.video import write_video

HEADER = "narration_id,participant_id,video_id,narration_timestamp,start_timestamp,stop_timestamp,narration,verb,noun\n"
ROWS = [
    ("P01_01_0", "P01", "P01_01", "00:00:00.50", "00:00:06.00", "open fridge"),
    ("P01_01_1", "P01", "P01_01", "00:00:06.00", "00:00:07.50", "close fridge"),  # 1.5 s: shorter than a clip
    ("P02_01_0", "P02", "P02_01", "00:00:01.00", "00:00:07.20", "wash cup"),
    ("P02_01_1", "P02", "P02_01", "00:00:02.00", "00:00:07.90", "dry cup"),
    ("P03_01_0", "P03", "P03_01", "00:00:00.00", "00:00:05.10", "cut onion"),
    ("P03_01_1", "P03", "P03_01", "00:00:02.00", "00:00:07.90", "peel onion"),
]
FPS = {"P01_01": 50, "P02_01": 60, "P03_01": 50}


def write_csv(path, rows):
    path.write_text(HEADER + "".join(f"{n},{p},{v},{s},{s},{e},{t},x,y\n" for n, p, v, s, e, t in rows))
    return path


@pytest.fixture(scope="module")
def epic_root(tmp_path_factory):
    root = tmp_path_factory.mktemp("EPIC")
    for video, fps in FPS.items():
        folder = root / video[:3] / "videos"
        folder.mkdir(parents=True)
        write_video(folder / f"{video}.MP4", np.stack([barcode_frame(i) for i in range(8 * fps)]), fps=fps)
    write_csv(root / "EPIC_100_train.csv", ROWS)
    return root


def expected_indices(start, fps):
    times = start + np.arange(41) / 8
    return [int(np.ceil(t * fps - 0.5 - 1e-9)) for t in times]  # nearest, ties to the earlier frame


def test_timestamps():
    assert parse_timestamp("00:01:02.50", "x") == 62.5
    for bad in ("1:2:3", "00:61:00.00", "00:00:xx", ""):
        with pytest.raises(SourceError, match="HH:MM:SS.ss"):
            parse_timestamp(bad, "x")


def test_convert_epic(epic_root, tmp_path):
    from h2r_bench.dataset import layout
    from h2r_bench.dataset.loader import PairedClipDataset, PairedClipLoader

    out = tmp_path / "epic"
    report = convert_epic(epic_root, epic_root / "EPIC_100_train.csv", out, test_clips=1, seed=0, progress=False)
    assert report.skipped_short == ["P01_01_1: segment lasts 1.50 s, a clip needs 5.00 s"]
    assert report.clips == {"train": 2, "seen": 1, "unseen": 1}  # the unseen kitchen's other clip is dropped
    kitchens = {name: set(report.kitchens[name]) for name in ("train", "seen", "unseen")}
    assert not kitchens["unseen"] & (kitchens["train"] | kitchens["seen"])  # unseen kitchens never in train
    assert kitchens["seen"] <= kitchens["train"]
    for name in ("train", "seen", "unseen"):
        ds = PairedClipDataset(out / name)
        assert ds.human_only and layout.ROBOT_KEY not in ds.info.features
        assert ds.info.extra["rule"].startswith("segment")
        for clip_id in ds.clip_ids:
            clip = ds.clip(clip_id)
            row = next(r for r in ROWS if r[0] == clip.meta["narration_id"])
            assert clip.task == row[5] and clip.robot is None  # narration as task
            assert clip.meta["kitchen_id"] == row[1] and clip.meta["seen"] == {"seen": True, "unseen": False}.get(name)
            fps = FPS[row[2]]
            assert [read_barcode(f) for f in clip.human] == expected_indices(clip.meta["clip_start_s"], fps)
        batch = next(iter(PairedClipLoader(out / name)))
        assert batch.robot is None and batch.first_robot_frame is None and batch.human.shape[1:] == (41, 224, 416, 3)
    # P01_01_0 starts at 0.50 s at 50 fps: frame k is source 25 + 6.25 k, ties (k = 2: 37.5) to the earlier
    clip = PairedClipDataset(out / "train" if "P01" in kitchens["train"] else out / "unseen")
    first = [c for c in clip.clip_ids if "P01-01-0" in c]
    if first:
        assert [read_barcode(f) for f in clip.clip(first[0]).human][:3] == [25, 31, 37]


@pytest.mark.slow
def test_pad(epic_root, tmp_path):
    out = tmp_path / "padded"
    report = convert_epic(epic_root, epic_root / "EPIC_100_train.csv", out, test_clips=1, pad=True, progress=False)
    assert report.padded == ["P01_01_1"] and not report.skipped_short and sum(report.clips.values()) == 5
    assert json.loads((out / "train" / "h2r_bench" / "info.json").read_text())["extra"]["rule"].startswith("pad")


def test_bad_input(epic_root, tmp_path):
    bad_time = write_csv(tmp_path / "bad_time.csv", ROWS[:2] + [("P02_01_0", "P02", "P02_01", "00:00:1.0", "00:00:07.20", "x")])
    with pytest.raises(SourceError, match=r"bad_time.csv:4: timestamp '00:00:1.0'"):
        convert_epic(epic_root, bad_time, tmp_path / "o1", test_clips=1, progress=False)
    missing = write_csv(tmp_path / "missing.csv", ROWS + [("P04_01_0", "P04", "P04_01", "00:00:00.00", "00:00:06.00", "x")])
    with pytest.raises(SourceError, match=r"P04_01.MP4: video of P04_01_0 \(line 8\) is missing"):
        convert_epic(epic_root, missing, tmp_path / "o2", test_clips=1, progress=False)
    short = write_csv(tmp_path / "short.csv", [ROWS[1]])
    with pytest.raises(SourceError, match="no segment yields a clip"):
        convert_epic(epic_root, short, tmp_path / "o3", test_clips=1, progress=False)
    for name in ("o1", "o2", "o3"):
        assert not (tmp_path / name).exists() or not any((tmp_path / name).iterdir())  # never a partial split


# ---- EPIC-Fields cameras (--fields) ------------------------------------------------------------------------
FX, FY, CX, CY, DIST = 230.0, 231.0, 228.0, 128.0, [0.01, -0.002, 0.0005, -0.0003]
MISSING_FRAME = expected_indices(0.5, 50)[3] + 1  # P01_01's clip (start 0.5 s) frame 3: not registered


def colmap_rotation(q):
    """COLMAP's qvec2rotmat (w, x, y, z), written out as the reference."""
    w, x, y, z = q
    return np.array([[1 - 2 * y * y - 2 * z * z, 2 * x * y - 2 * w * z, 2 * z * x + 2 * w * y],
                     [2 * x * y + 2 * w * z, 1 - 2 * x * x - 2 * z * z, 2 * y * z - 2 * w * x],
                     [2 * z * x - 2 * w * y, 2 * y * z + 2 * w * x, 1 - 2 * x * x - 2 * y * y]])


def w2c_pose(index):
    """A camera turning about a fixed axis at a constant rate and moving on a line (slerp + lerp are exact)."""
    angle = 0.002 * index
    axis = np.array([0.3, 0.9, 0.2]) / np.linalg.norm([0.3, 0.9, 0.2])
    q = np.array([np.cos(angle / 2), *(np.sin(angle / 2) * axis)])
    centre = np.array([0.1, -0.2, 0.3]) + 0.001 * index * np.array([1.0, 0.5, -0.2])
    t = -colmap_rotation(q) @ centre
    return [*q.tolist(), *t.tolist()]


def write_fields(folder, video, frames, layout="dict"):
    folder.mkdir(exist_ok=True)
    images = {f"frame_{i:010d}.jpg": w2c_pose(i) for i in frames}
    if layout == "list":
        images = [[*pose, name] for name, pose in images.items()]
    camera = {"id": 1, "model": "OPENCV", "width": 456, "height": 256, "params": [FX, FY, CX, CY, *DIST]}
    (folder / f"{video}.json").write_text(json.dumps({"camera": camera, "images": images, "points": []}))


def test_convert_epic_fields(epic_root, tmp_path):
    from h2r_bench.calibration import clip_calibration
    from h2r_bench.dataset.loader import PairedClipDataset

    fields = tmp_path / "fields"
    write_fields(fields, "P01_01", [i for i in range(1, 8 * 50 + 1) if i != MISSING_FRAME])
    write_fields(fields, "P02_01", range(1, 8 * 60 + 1, 60), layout="list")  # one frame a second: too sparse
    out = tmp_path / "epic"
    report = convert_epic(epic_root, epic_root / "EPIC_100_train.csv", out, test_clips=1, seed=0, progress=False,
                          fields=fields)
    assert report.fields_missing == ["P03_01"] and report.fields_interpolated == 1
    assert len(report.fields_poses_dropped) == 2 and all("P02-01" in c for c in report.fields_poses_dropped)
    clips = [ds.clip(c) for name in ("train", "seen", "unseen") for ds in [PairedClipDataset(out / name)] for c in ds.clip_ids]
    assert len(clips) == 4
    checked = 0
    for clip in clips:
        calib = clip_calibration(clip.meta, {})
        video = clip.meta["video_id"]
        if video == "P03_01":  # no JSON: the documented default, recorded
            assert calib.source == "default" and "intrinsics" in calib.defaults
            assert "no P03_01.json" in clip.meta["epic_fields"]["reason"]
            continue
        assert calib.source == "epic-fields" and calib.distortion == pytest.approx(DIST)
        # 456x256 -> the 426x240 video (x 426/456, y 240/256) -> cover 416x235, crop 5 rows off the top
        assert (calib.width, calib.height) == (416, 224)
        assert calib.fx == pytest.approx(FX * 416 / 456) and calib.fy == pytest.approx(FY * 235 / 256)
        assert calib.cx == pytest.approx(208.0) and calib.cy == pytest.approx(CY * 235 / 256 - 5)
        if video == "P02_01":
            assert calib.camera_to_world is None and "camera_to_world" in calib.defaults
            assert "poses dropped" in clip.meta["epic_fields"]["poses_dropped"]
            continue
        assert clip.meta["clip_start_s"] == 0.5 and clip.meta["epic_fields"]["interpolated_frames"] == [3]
        anchor = np.asarray(clip.meta["epic_fields"]["world_from_colmap"])
        point = np.array([0.4, -0.1, 2.5, 1.0])  # a world point of the reconstruction, in view
        poses = calib.poses(41)
        for k, src in enumerate(expected_indices(0.5, 50)):
            pose = w2c_pose(src + 1)
            cam = colmap_rotation(pose[:4]) @ point[:3] + np.array(pose[4:])
            u, v = FX * cam[0] / cam[2] + CX, FY * cam[1] / cam[2] + CY  # pixel in the 456x256 frame
            want = (u * 416 / 456, v * 235 / 256 - 5)  # the same pixel in the protocol frame
            ours = np.linalg.inv(poses[k]) @ (anchor @ point)
            got = (calib.fx * ours[0] / ours[2] + calib.cx, calib.fy * ours[1] / ours[2] + calib.cy)
            assert got == pytest.approx(want, abs=1e-3), k
        checked += 1
    assert checked == 1  # the P01_01 clip went through the round trip


def test_fields_bad_input(epic_root, tmp_path):
    fields = tmp_path / "fields"
    write_fields(fields, "P01_01", range(1, 400))
    (fields / "P02_01.json").write_text("{not json")
    with pytest.raises(SourceError, match=r"P02_01.json: not readable JSON"):
        convert_epic(epic_root, epic_root / "EPIC_100_train.csv", tmp_path / "o1", test_clips=1, progress=False, fields=fields)
    (fields / "P02_01.json").write_text(json.dumps({"camera": {"model": "SIMPLE_RADIAL", "width": 456, "height": 256,
                                                               "params": [1, 2, 3, 4]}, "images": {}}))
    with pytest.raises(SourceError, match=r"P02_01.json: camera model 'SIMPLE_RADIAL'"):
        convert_epic(epic_root, epic_root / "EPIC_100_train.csv", tmp_path / "o2", test_clips=1, progress=False, fields=fields)
    with pytest.raises(SourceError, match="--fields must be a folder"):
        convert_epic(epic_root, epic_root / "EPIC_100_train.csv", tmp_path / "o3", test_clips=1, progress=False,
                     fields=tmp_path / "nowhere")
    for name in ("o1", "o2", "o3"):
        assert not (tmp_path / name).exists() or not any((tmp_path / name).iterdir())


# ---- issue 23: data loss, a killed conversion, frames that carry their own index -----------------------------
def test_overwrite_never_deletes_a_folder_that_is_not_a_split(epic_root, tmp_path):
    from h2r_bench.errors import DatasetError

    out = tmp_path / "epic"
    (out / "train").mkdir(parents=True)
    (out / "train" / "NOTES.txt").write_text("mine")
    (out / "seen" / "photos").mkdir(parents=True)
    (out / "seen" / "photos" / "a.jpg").write_bytes(b"precious")
    with pytest.raises(DatasetError, match="is not an h2r-bench split"):
        convert_epic(epic_root, epic_root / "EPIC_100_train.csv", out, test_clips=1, overwrite=True, progress=False)
    assert (out / "train" / "NOTES.txt").read_text() == "mine"
    assert (out / "seen" / "photos" / "a.jpg").read_bytes() == b"precious"
    links = tmp_path / "links"  # an --out whose train folder is the source tree itself
    links.mkdir()
    (links / "train").symlink_to(epic_root)
    with pytest.raises(DatasetError, match="holds an input"):
        convert_epic(epic_root, epic_root / "EPIC_100_train.csv", links, test_clips=1, overwrite=True, progress=False)
    assert (epic_root / "EPIC_100_train.csv").is_file() and (epic_root / "P01" / "videos" / "P01_01.MP4").is_file()


def test_a_killed_conversion_leaves_nothing_after_the_next_run(epic_root, tmp_path):
    """kill -9 while the splits are being written, then convert again: the temporary folder is swept."""
    import os
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "epic"
    out.mkdir()
    cmd = [sys.executable, "-m", "h2r_bench.cli", "data", "convert", "epic", "--src", str(epic_root),
           "--annotations", str(epic_root / "EPIC_100_train.csv"), "--out", str(out), "--test-clips", "1"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not any("tmp" in p.name for p in out.iterdir()):
        assert proc.poll() is None, "the conversion ended before it could be killed"
        time.sleep(0.02)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert any("tmp" in p.name for p in out.iterdir())
    done = subprocess.run(cmd, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[-2000:]
    assert sorted(p.name for p in out.iterdir()) == ["seen", "train", "unseen"]


@pytest.mark.slow
def test_many_segments_per_video_keep_every_frame_index(tmp_path):
    """8 kitchens, one 50 fps video each, 5 overlapping segments per video: every written frame is the source frame
    the protocol picks. lerobot's default AV1 preset wrote 2 of these 2,050 frames with blocks of other frames."""
    from synthetic_sources import BITS

    from h2r_bench.dataset.loader import PairedClipDataset

    rng = np.random.default_rng(0)
    rows = []
    for p in range(1, 9):
        video = f"P{p:02d}_01"
        folder = tmp_path / "src" / video[:3] / "videos"
        folder.mkdir(parents=True)
        write_video(folder / f"{video}.MP4", np.stack([barcode_frame(i) for i in range(24 * 50)]), fps=50, lossless=False)
        for s in range(5):
            start = float(rng.uniform(0, 17))
            stop = min(start + float(rng.uniform(5.2, 12)), 23.5)
            rows.append((f"{video}_{s}", video[:3], video, f"00:00:{start:05.2f}", f"00:00:{stop:05.2f}", f"task {s}"))
    src = tmp_path / "src"
    csv = write_csv(src / "EPIC_100_train.csv", rows)
    out = tmp_path / "out"
    report = convert_epic(src, csv, out, test_clips=4, progress=False)
    assert sum(report.clips.values()) == 49
    for name in ("train", "seen", "unseen"):
        ds = PairedClipDataset(out / name)
        for clip_id in ds.clip_ids:
            clip = ds.clip(clip_id)
            want = [i % (1 << BITS) for i in expected_indices(clip.meta["clip_start_s"], 50)]
            assert [read_barcode(f) for f in clip.human] == want, clip_id
