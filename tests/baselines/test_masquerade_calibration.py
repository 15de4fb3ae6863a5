"""Calibrated retargeting: the fit recovers a known hand -> gripper mapping on synthetic data, the shipped file
loads and is used, a file for another rig or a corrupt one is a clear error, and the rule stays available."""

from __future__ import annotations

import hashlib
import json

import numpy as np
import pytest

from h2r_bench.baselines.masquerade import calibrate
from h2r_bench.baselines.masquerade.retarget import INDEX_TIP, THUMB_TIP, retarget
from h2r_bench.errors import ModelError


def synthetic_hand(t: int = 41, seed: int = 0) -> np.ndarray:
    """(T, 21, 3) keypoints of a rigid hand that turns and moves, the thumb-index aperture closing at frame 15."""
    rng = np.random.default_rng(seed)
    base = rng.normal(scale=0.03, size=(21, 3))
    out = np.empty((t, 21, 3))
    for k in range(t):
        a = 0.02 * k + rng.normal(scale=0.01)
        rot = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
        pts = base @ rot.T + np.array([0.3 + 0.005 * k, 0.1, 0.9])
        aperture = 0.09 if k < 15 else 0.05
        mid = 0.5 * (pts[THUMB_TIP] + pts[INDEX_TIP])
        axis = rot @ np.array([1.0, 0, 0])
        pts[THUMB_TIP], pts[INDEX_TIP] = mid - axis * aperture / 2, mid + axis * aperture / 2
        out[k] = pts
    return out


def recorded_from(kp3d: np.ndarray, offset: np.ndarray, close_at: int) -> tuple[np.ndarray, np.ndarray]:
    """A robot that holds where the calibration says: grip site = midpoint + H offset; closed from ``close_at``."""
    from h2r_bench.envs.geometry import quat_from_mat, rot_z
    from h2r_bench.envs.robot import DOWN

    frames = calibrate.hand_frames(kp3d)
    mid, _ = calibrate.midpoints_and_apertures(kp3d)
    yaw = calibrate.hand_yaw(frames) + 0.3
    eef = np.concatenate([mid + np.einsum("tij,j->ti", frames, offset),
                          np.stack([quat_from_mat(rot_z(y) @ DOWN) for y in yaw])], 1)
    gripper = np.where(np.arange(len(kp3d)) >= close_at, 0.044, 0.08)
    return eef, gripper


def test_the_fit_recovers_a_known_offset_yaw_and_closing():
    truth = np.array([0.012, -0.034, -0.021])
    samples = []
    for seed in range(6):
        kp = synthetic_hand(seed=seed)
        eef, gripper = recorded_from(kp, truth, close_at=17)  # the robot closes 2 frames after the hand's aperture
        samples.append(calibrate.clip_samples(kp, eef, gripper, {"contact": 1.0, "release": 4.0}, 8.0))
    entry, quality = calibrate.fit_task(samples)
    np.testing.assert_allclose(entry["offset_m"], truth, atol=1e-4)
    assert entry["yaw_mode"] == "hand" and entry["yaw_offset_rad"] == pytest.approx(0.3, abs=1e-3)
    assert entry["shift_frames"] == 2 and 0.05 < entry["close_below_m"] <= 0.09
    assert quality["gripper_agreement"] == 100.0 and quality["offset_residual_cm"] < 0.01
    # and retargeting with the fit puts the gripper where the robot was
    task = calibrate._task(entry)
    kp = synthetic_hand(seed=9)
    eef, gripper = recorded_from(kp, truth, close_at=17)
    targets = retarget(kp, smooth=1, calibration=task)
    holding = np.arange(41) > 25  # past the close profile
    np.testing.assert_allclose(targets.pos[holding], eef[holding, :3], atol=1e-6)
    assert np.array_equal(targets.opening < 0.07, gripper < 0.07)


def test_the_shipped_calibration_loads_with_its_provenance():
    cal = calibrate.load_calibration()
    prov = cal.provenance()
    assert prov["robot"] == "panda" and prov["command"].startswith("python -m h2r_bench.baselines.masquerade.calibrate")
    assert [f["split"] for f in prov["fitted_on"]] == ["sim-h2r/train", "sim-epic/train"]
    assert set(cal.sources) == {"gt", "mediapipe"}
    name, entry = cal.for_task("grab the cup", "gt")
    assert name == "grab_cup, gt fit" and entry.offset.shape == (3,)
    assert cal.for_task("juggle three oranges", "mediapipe")[0] == "*, mediapipe fit"  # an unknown text: the pooled fit
    assert 0.5 < cal.depth_scale("mediapipe", True) < 2
    # estimated hands carry a depth prior per task (floor, anchor height, the closing rule that finds the anchor)
    priors = {t: e.depth_prior for t, e in cal.sources["mediapipe"].items()}
    assert all(p is not None and -0.2 < p.floor_m < 0.1 for p in priors.values())
    assert priors["pick_place"].grasp_height_m is not None and priors["*"].grasp_height_m is None
    assert all(e.depth_prior is None for e in cal.sources["gt"].values())  # ground-truth hands are placed already


@pytest.mark.parametrize("change, match", [
    (lambda d: d.update(robot="ur5e"), "is for robot 'ur5e'"),
    (lambda d: d.update(format="something/9"), "format 'something/9'"),
    (lambda d: d["sources"]["gt"]["tasks"].pop("*"), "no '\\*' entry"),
    (lambda d: d["sources"]["gt"]["tasks"]["grab_cup"].update(offset_m=[1, 2]), "out-of-range"),
    (lambda d: d["sources"]["mediapipe"].update(depth_scale={"still": 40.0}), "depth scale"),
    (lambda d: d["sources"]["mediapipe"]["tasks"]["pick_place"]["depth_prior"].update(floor_m=float("nan")),
     "floor_m: NaN is not a finite number"),  # refused as it is read (h2r_bench.safejson), before the range check
    (lambda d: d["sources"]["mediapipe"]["tasks"]["pick_place"]["depth_prior"].pop("close_below_m"), "malformed"),
])
def test_a_file_for_another_rig_or_a_corrupt_one_is_a_clear_error(tmp_path, change, match):
    data = json.loads(calibrate.SHIPPED.read_text())
    change(data)
    path = tmp_path / "cal.json"
    path.write_text(json.dumps(data))
    with pytest.raises(ModelError, match=match):
        calibrate.load_calibration(path)
    path.write_text("{not json")
    with pytest.raises(ModelError, match="not valid JSON"):
        calibrate.load_calibration(path)
    with pytest.raises(ModelError, match="no such file"):
        calibrate.load_calibration(tmp_path / "absent.json")


def test_the_model_records_its_retargeting_and_keeps_the_rule():
    from h2r_bench.models import load_model

    calibrated = load_model("masquerade-gt-pose").info()["retarget"]
    assert calibrated["format"] == calibrate.FORMAT and calibrated["fitted_on"][0]["split"] == "sim-h2r/train"
    digest = "sha256:" + hashlib.sha256(calibrate.SHIPPED.read_bytes()).hexdigest()
    assert calibrated["file"] == "shipped" and calibrated["sha256"] == digest and "--split sim-h2r/train" in calibrated["command"]
    assert load_model("masquerade-gt-pose", retarget="rule").info()["retarget"] == {"rule": "uncalibrated (thumb-index midpoint)"}
    with pytest.raises(ModelError, match="retarget must be one of calibrated, rule"):
        load_model("masquerade", retarget="magic")
