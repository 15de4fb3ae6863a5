"""Masquerade's stages on small inputs they can be checked on exactly (no rendering)."""

import json

import numpy as np
import pytest

from h2r_bench.baselines.masquerade.inpaint import TemporalInpainter
from h2r_bench.baselines.masquerade.retarget import MAX_OPENING, retarget
from h2r_bench.baselines.masquerade.segment import keypoint_region
from h2r_bench.calibration import Calibration, default_calibration, load_camera
from h2r_bench.errors import SourceError


def hand_at(center, spread=0.06):
    """21 keypoints of a flat hand: thumb tip (4) and index tip (8) ``spread`` apart in x."""
    kp = np.tile(np.asarray(center, float), (21, 1))
    kp[:, 1] += np.linspace(-0.05, 0.05, 21)
    kp[4] = np.asarray(center) + [-spread / 2, 0, 0]
    kp[8] = np.asarray(center) + [spread / 2, 0, 0]
    return kp


def test_retarget_position_opening_and_lost_frames():
    num = 12
    kp = np.full((num, 21, 3), np.nan)
    for t in range(2, 6):
        kp[t] = hand_at([0.1 * t, 0, 1.0])
    kp[11] = hand_at([0.5, 0, 1.0], spread=0.2)
    tg = retarget(kp, smooth=1, carry=2)
    assert np.allclose(tg.pos[3], [0.3, 0, 1.0]) and np.isclose(tg.opening[3], 0.06 - 0.015)
    assert tg.opening[11] == MAX_OPENING  # clipped to the Panda's stroke
    assert np.allclose(tg.pos[0], tg.pos[2])  # before the first sighting: the first target
    assert tg.carried.tolist() == [False] * 6 + [True, True] + [False] * 4  # two frames carried forward
    assert tg.held.tolist() == [True, True] + [False] * 6 + [True] * 3 + [False]
    assert np.allclose(tg.mat[3] @ tg.mat[3].T, np.eye(3)) and np.isclose(np.linalg.det(tg.mat[3]), 1.0)
    assert np.allclose(tg.mat[3][:, 2], [0, 0, -1], atol=1e-6)  # default: approach straight down
    assert retarget(np.full((4, 21, 3), np.nan)) is None


def test_temporal_inpainting_restores_a_still_background():
    rng = np.random.default_rng(0)
    background = rng.integers(0, 255, (1, 48, 64, 3), dtype=np.uint8).repeat(6, 0)
    video, masks = background.copy(), np.zeros((6, 48, 64), bool)
    for t in range(6):  # a square "hand" sweeping across; every pixel is free in some frame
        masks[t, 10:30, 8 * t : 8 * t + 16] = True
        video[t][masks[t]] = (255, 200, 150)
    out = TemporalInpainter()(video, masks, still=True)
    assert np.array_equal(out.frames, background) and out.residue.sum() == 0
    masks[:, 40:44, 0:4] = True  # hidden in every frame: spatial inpainting, counted as residue
    out = TemporalInpainter()(video, masks, still=True)
    assert out.residue.tolist() == [16] * 6


def test_keypoint_region_covers_hand_and_forearm():
    kp = np.zeros((21, 2))
    kp[0] = (50, 50)  # wrist
    kp[9] = (50, 30)  # middle knuckle: fingers point up, forearm runs down
    kp[5], kp[17] = (58, 32), (42, 32)
    kp[1:] += np.random.default_rng(1).uniform(-3, 3, (20, 2)) + [0, -15]
    region = keypoint_region(kp, 120, 100)
    assert region[40, 50] and region[100, 50] and not region[10, 5]


def test_camera_file(tmp_path):
    path = tmp_path / "cam.json"
    path.write_text(json.dumps({"width": 456, "height": 256, "fovy_deg": 58.0,
                                "robot_bases": {"right": [0, -0.2, 1.1, 1, 0, 0, 0]}}))
    cal = load_camera(path).to_protocol()
    assert (cal.width, cal.height) == (416, 224)  # 456x256 -> 416x234 -> crop 5 rows
    assert np.isclose(cal.cy, 128 * 234 / 256 - 5) and np.isclose(cal.cx, 208.0)
    assert cal.robot_base("right")[1] == -0.2 and cal.robot_base("left")[1] == 0.2  # default shoulder
    again = Calibration.from_dict(cal.to_dict())
    assert np.isclose(again.fovy_deg, cal.fovy_deg)
    assert default_calibration().defaults == ["intrinsics", "camera_to_world", "robot_bases"]
    assert load_camera(tmp_path / "cam.json").defaults == ["camera_to_world"]  # no poses given: the default is recorded
    for bad, why in (({"width": 10}, "width"), ({"width": 4, "height": 4}, "intrinsics"),
                     ({"width": 4, "height": 4, "fovy_deg": 50, "camera_to_world": [[1, 2]]}, "camera_to_world")):
        path.write_text(json.dumps(bad))
        with pytest.raises(SourceError, match=why):
            load_camera(path)
    with pytest.raises(SourceError, match="does not exist"):
        load_camera(tmp_path / "none.json")


def test_hands_without_a_robot_base_are_relabelled_or_dropped():
    from h2r_bench.baselines.masquerade.hands import HandTrack, keep_known_arms

    right, left = HandTrack.empty("right", 4), HandTrack.empty("left", 4)
    right.kp3d[[0, 1]], right.kp2d[[0, 1]] = 1.0, 1.0
    left.kp3d[[1, 2]], left.kp2d[[1, 2]] = 2.0, 2.0
    tracks, dropped = keep_known_arms({"right": right, "left": left}, {"right"})
    assert tracks["right"].present.tolist() == [True, True, True, False] and tracks["right"].relabelled == 1
    assert dropped == 1 and not tracks["left"].present.any()  # frame 1: a second hand with no arm for it


def test_hand_masks_hook_for_the_edit_api_covers_the_hand():
    """edit-api's ``mask=hand`` reads the segmentation stage through ``segment.hand_masks``."""
    from h2r_bench.baselines.edit_api.adapter import hand_masks
    from h2r_bench.dataset.loader import PairedClipDataset

    ds = PairedClipDataset("h2r_bench/data/sim-h2r/tiny", with_labels=True)
    clip = ds.clip(ds.clip_ids[0])
    masks, truth = hand_masks(clip.human[:12]), clip.extras["human_mask"][:12]
    assert masks.shape == truth.shape and masks.dtype == bool
    seen = truth.any(axis=(1, 2)) & masks.any(axis=(1, 2))
    assert seen.sum() >= 6 and (masks & truth)[seen].sum() > 0.5 * truth[seen].sum()  # most of the hand is covered


def test_probes_move_the_targets_or_keep_the_gripper_open():
    """shift_cm / never_close (the metric probes of docs/metrics.md) change exactly what they name."""
    from h2r_bench.baselines.masquerade.pipeline import probe
    from h2r_bench.baselines.masquerade.retarget import MAX_OPENING, GripperTargets

    n = 5
    t = GripperTargets(np.zeros((n, 3)), np.tile(np.eye(3), (n, 1, 1)), np.linspace(0.0, 0.08, n), np.ones(n, bool),
                       np.zeros(n, bool), np.zeros(n, bool))
    moved = probe(t, 5.0, False)
    np.testing.assert_allclose(moved.pos - t.pos, np.tile([0, 0.05, 0], (n, 1)))
    np.testing.assert_array_equal(moved.opening, t.opening)
    opened = probe(t, 0.0, True)
    assert np.all(opened.opening == MAX_OPENING) and np.array_equal(opened.pos, t.pos)
    assert probe(t, 0.0, False) is t


def test_mediapipe_hands_print_no_tflite_absl_or_protobuf_lines():
    """issue 30: every Masquerade run printed TFLite's XNNPACK line, absl's pre-init note and W0000 feedback-manager
    lines, and protobuf's GetPrototype deprecation warning; the hand stage now prints none of them."""
    import subprocess
    import sys

    code = (
        "from h2r_bench.dataset.loader import PairedClipLoader\n"
        "from h2r_bench.baselines.masquerade.hands import MediaPipeHands\n"
        "batch = next(iter(PairedClipLoader('sim-h2r/tiny', batch_size=1)))\n"
        "tracks = MediaPipeHands()(batch.human[0][:12], batch.calibration[0])\n"
        "print(sum(int((t.score > 0).sum()) for t in tracks.values()))\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    assert int(done.stdout.split()[-1]) > 0, "no hand found: the test would not see the per-detection warnings"
    for noise in ("XNNPACK", "absl::InitializeLog", "inference_feedback_manager", "GetPrototype", "W0000"):
        assert noise not in done.stderr, done.stderr[-2000:]
