"""`masquerade` / `masquerade-gt-pose` on the embedded tiny split: the robot lands where the hand was."""

import json

import numpy as np
import pytest

from h2r_bench.dataset.loader import PairedClipLoader
from h2r_bench.models import ModelInput, load_model
from h2r_bench.splits import resolve_split


@pytest.fixture(scope="module")
def first_clip():
    split = resolve_split("sim-h2r/tiny")
    return next(iter(PairedClipLoader(split.root, with_labels=True)))


@pytest.mark.slow
def test_gt_pose_puts_the_robot_where_the_reference_has_it(first_clip):
    from h2r_bench.metrics.pixel import pixel_metrics

    model = load_model("masquerade-gt-pose")
    assert model.uses_privileged and model.info()["privileged"] is True
    inputs = ModelInput.from_batch(first_clip, "h2r", [0], with_privileged=True)
    assert inputs.calibration[0].source == "sim recipe"
    video = model.check_output(model.generate(inputs), inputs)[0].numpy()
    diag = model.diagnostics(first_clip.clip_ids[0])
    assert diag["arms"] == 1 and diag["frames_without_hand"] == 0 and diag["lighting"] == first_clip.meta[0]["lighting_id"]
    human, robot = first_clip.human[0].numpy(), first_clip.robot[0].numpy()
    labels = first_clip.labels[0]
    changed = np.abs(video.astype(int) - human.astype(int)).max(-1) > 0
    hand, ref_robot = labels["human_mask"], labels["robot_mask"]
    assert changed[hand].mean() > 0.9  # the hand is gone
    overlap = (changed & ref_robot).sum() / ref_robot.sum()
    assert overlap > 0.6, overlap  # our arm covers most of the reference arm
    assert pixel_metrics(video, robot)["psnr"] > pixel_metrics(human, robot)["psnr"]


@pytest.mark.slow
def test_masquerade_detects_the_sim_hand_with_mediapipe(first_clip):
    model = load_model("masquerade", physics=False)
    inputs = ModelInput.from_batch(first_clip, "h2r", [0])
    assert inputs.privileged is None  # estimates everything from the video
    model.generate(inputs)
    diag = model.diagnostics(first_clip.clip_ids[0])
    assert diag["hands_seen"] == ["right"] and diag["frames_without_hand"] < 30  # measured: 68% detected on sim-h2r/tiny


def test_run_records_diagnostics_and_the_privileged_mark(tmp_path):
    from h2r_bench.leaderboard.submission import load_submission
    from h2r_bench.runner import RunConfig, run

    result = run(RunConfig(model="masquerade-gt-pose", limit=2, out=tmp_path / "run", progress=False,
                           model_args={"physics": False}))
    row = result["per_clip"][0]
    assert row["diagnostics"]["frames"] == 41 and result["diagnostics"]["frames"]["n"] == 2
    assert result["diagnostics"]["frames"]["sum"] == 82 and row["diagnostics"]["arms"] == 1
    assert row["diagnostics"]["frames_wrong_hand"] == 0  # the split says: right hand only
    assert result["diagnostics"]["frames_tracking_error"]["sum"] == sum(
        r["diagnostics"]["frames_tracking_error"] for r in result["per_clip"])
    assert result["model"]["privileged"] is True
    lines = (tmp_path / "run" / "per_clip.jsonl").read_text().splitlines()
    assert json.loads(lines[0])["diagnostics"] == row["diagnostics"]
    sub = load_submission(tmp_path / "run" / "submission.json")  # the schema takes the diagnostics
    assert sub["metrics"]["model"]["privileged"] is True
    # the robot is where the reference robot is, the hand is gone
    from h2r_bench.dataset import layout
    from h2r_bench.predictions import load_prediction

    split = resolve_split("sim-h2r/tiny")
    clip_id = row["clip_id"]
    video = load_prediction(tmp_path / "run" / "predictions", clip_id)
    first = next(iter(PairedClipLoader(split.root, clip_ids=[clip_id], with_labels=True)))
    labels, human = first.labels[0], first.human[0].numpy()
    changed = np.abs(video.astype(int) - human.astype(int)).max(-1) > 0
    assert changed[labels["human_mask"]].mean() > 0.9
    assert (changed & labels["robot_mask"]).sum() / labels["robot_mask"].sum() > 0.6
    assert layout.ROBOT_KEY in layout.load_info(split.root).features


def test_the_crop_search_finds_missed_hands_where_they_are(first_clip):
    """Crops where the full frame missed the hand: more frames found, their pixels mapped back onto the true hand."""
    from h2r_bench.baselines.masquerade.hands import MediaPipeHands, for_known_arms
    from h2r_bench.envs.camera import project

    video, calib = first_clip.human[0].numpy(), first_clip.calibration[0]
    plain = for_known_arms(MediaPipeHands(search=False)(video, calib), calib)[0]["right"]
    searched = for_known_arms(MediaPipeHands()(video, calib), calib)[0]["right"]
    assert searched.present.sum() > plain.present.sum()
    truth = np.asarray(first_clip.labels[0]["hand_keypoints"][:, 0], float)
    pos, mat = calib.mujoco_poses(len(truth))
    px = project(truth, pos[:, None], mat[:, None], calib.fovy_deg, calib.width, calib.height)
    new = searched.present & ~plain.present & (np.abs(truth).sum(axis=(1, 2)) > 0)
    assert new.any()
    assert np.median(np.linalg.norm(searched.kp2d[new] - px[new], axis=-1)) < 12  # px, on a 416 x 224 frame


def test_default_masquerade_records_how_it_placed_the_hand(tmp_path):
    """The run of the default model: its depth stage's record is a diagnostic like the others (a JSON scalar)."""
    from h2r_bench.runner import RunConfig, run

    result = run(RunConfig(model="masquerade", limit=1, out=tmp_path / "run", progress=False,
                           model_args={"physics": False}))
    depth = result["per_clip"][0]["diagnostics"]["hand_depth"]
    assert isinstance(depth, str) and depth.startswith("right: scale ") and "smoothed over 9 frames" in depth
