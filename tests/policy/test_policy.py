"""Video-to-policy: trajectories in the dataset's action convention, the kinematic fit, KeypointNet weights, execute."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import h2r_bench
from h2r_bench.errors import EnvOptionError, H2RError, WeightsUnavailableError

TINY = Path(h2r_bench.__file__).parent / "data" / "sim-h2r" / "tiny"
CLI = [sys.executable, "-m", "h2r_bench.cli"]
TINY_FIRST = "sim-h2r-tiny-000000"


def _random_weights(path: Path, camera: str = "fixed") -> Path:
    import torch

    from h2r_bench.policy.estimator import save_weights
    from h2r_bench.policy.net import KeypointNet, KeypointNetConfig

    torch.manual_seed(0)
    net = KeypointNet(KeypointNetConfig(stem=4, channels=4, dilations=(1,)))
    return save_weights(path, {"keypoints": net}, {"split": "test", "camera": camera, "command": "random"})


def _random_grip_weights(path: Path) -> Path:
    import torch

    from h2r_bench.policy.estimator import save_weights
    from h2r_bench.policy.grip import GripNet, GripNetConfig
    from h2r_bench.policy.net import KeypointNet, KeypointNetConfig

    torch.manual_seed(0)
    nets = {"keypoints": KeypointNet(KeypointNetConfig(stem=4, channels=4, dilations=(1,))),
            "grip": GripNet(GripNetConfig(channels=(4, 4, 4), hidden=8))}
    return save_weights(path, nets, {"split": "test", "camera": "fixed", "command": "random", "grip": {"command": "random"}})


def _tiny_labels(clip_id: str) -> dict:
    from h2r_bench.dataset.layout import load_extras

    return load_extras(TINY, clip_id, keys=("joint_positions", "gripper", "camera_poses", "eef_pose"))


def test_kinematic_fit_recovers_the_recorded_pose_from_its_keypoints():
    """Forward kinematics reproduce the recorded grip site; fitting their exact projections gives the pose back,
    and pixel noise moves it by about a centimetre per pixel (the estimator's error budget)."""
    from h2r_bench.dataset.loader import PairedClipDataset
    from h2r_bench.envs.robot import GRIPPER_OPEN, REST_QPOS
    from h2r_bench.policy.kinematics import FINGERTIPS, PandaKinematics

    kin = PandaKinematics()
    cid = PairedClipDataset(TINY).clip_ids[0]
    lab = _tiny_labels(cid)
    rng = np.random.default_rng(0)
    q, opening, errs, noisy = REST_QPOS.copy(), 2 * GRIPPER_OPEN, [], []
    for t in range(0, 41, 4):
        kin.points(lab["joint_positions"][t], lab["gripper"][t])
        np.testing.assert_allclose(kin.grip()[0], lab["eef_pose"][t, :3], atol=2e-3)
        uv = kin.keypoints_2d(lab["joint_positions"][t], lab["gripper"][t], lab["camera_poses"][t])
        fit = kin.fit(uv, lab["camera_poses"][t], q, opening, iterations=30)
        q, opening = fit.q, fit.opening
        errs.append(np.linalg.norm(fit.pos - lab["eef_pose"][t, :3]))
        assert abs(fit.opening - lab["gripper"][t]) < 2e-3
        off = kin.fit(uv + rng.normal(0, 1.0, uv.shape), lab["camera_poses"][t], fit.q, fit.opening)
        noisy.append(np.linalg.norm(off.pos - fit.pos))
        swapped = uv.copy()  # the fingertips named the other way round: the fit matches them either way
        swapped[list(FINGERTIPS)] = uv[list(FINGERTIPS[::-1])]
        again = kin.fit(swapped, lab["camera_poses"][t], fit.q, fit.opening)
        assert np.linalg.norm(again.pos - fit.pos) < 1e-3 and abs(again.opening - fit.opening) < 1e-3
    assert max(errs) < 3e-3, errs
    assert 1e-4 < np.mean(noisy) < 0.02, noisy


def test_the_panda_alone_moves_as_the_world_panda_bit_for_bit(tmp_path, monkeypatch):
    """The fit's Panda compiled alone (kept as MJB in the cache home) gives the world Panda's keypoints, Jacobians and
    grip site exactly, compiled or reloaded; a damaged MJB is compiled again with a warning."""
    from h2r_bench.envs.scene import get_world
    from h2r_bench.policy import kinematics
    from h2r_bench.policy.kinematics import PandaKinematics

    monkeypatch.setenv("H2R_BENCH_CACHE", str(tmp_path))
    monkeypatch.chdir(tmp_path)  # MuJoCo logs the damaged file's warning to ./MUJOCO_LOG.TXT
    monkeypatch.setattr(kinematics, "_PANDA", None)
    world, camera = PandaKinematics(model=get_world().model), _tiny_labels(TINY_FIRST)["camera_poses"][0]
    rng = np.random.default_rng(0)
    poses = [np.concatenate([rng.uniform(world.rig.lower, world.rig.upper), [rng.uniform(0, 0.8)]]) for _ in range(20)]

    def same_as_world(alone):
        for x in poses:
            assert all(np.array_equal(a, b) for a, b in zip(alone.keypoints_2d_jacobian(x, camera),
                                                             world.keypoints_2d_jacobian(x, camera)))
            assert all(np.array_equal(a, b) for a, b in zip(alone.grip(), world.grip()))
        return True

    compiled = PandaKinematics()
    assert compiled.model.nbody < world.model.nbody and same_as_world(compiled)
    (saved,) = (tmp_path / "models").glob("panda-*.mjb")
    monkeypatch.setattr(kinematics, "_PANDA", None)
    assert same_as_world(PandaKinematics())  # reloaded from the file
    saved.write_bytes(b"not a model")
    monkeypatch.setattr(kinematics, "_PANDA", None)
    with pytest.warns(UserWarning, match="unreadable compiled Panda"):
        assert same_as_world(PandaKinematics())
    monkeypatch.setattr(kinematics, "_PANDA", None)
    assert same_as_world(PandaKinematics()) and saved.stat().st_size > 1000  # replaced by a good one


def test_grip_crop_shows_the_gripper_upright_at_the_centre():
    """Dots drawn where the gripper projects land where the crop promises: the crop centre at the centre, a point
    along the finger axis on the horizontal midline to one side, the hand above (on the midline when the gripper is
    seen edge-on, its fingers in line with the hand: frame 20 of this clip)."""
    import torch

    from h2r_bench.policy.grip import GripNetConfig, crop, crop_geometry
    from h2r_bench.policy.kinematics import PandaKinematics

    kin, config = PandaKinematics(), GripNetConfig(size=48)
    cid = _tiny_ids()[0]
    lab = _tiny_labels(cid)
    for t in (0, 20, 35):
        q, cam = lab["joint_positions"][t], lab["camera_poses"][t]
        geo = crop_geometry(kin, q[None], cam[None], config)
        kin.points(q, 0.08)
        pos, mat = kin.grip()
        centre = pos + mat[:, 2] * config.center_z
        dots = {"centre": centre, "finger": centre + 0.03 * mat[:, 0], "hand": centre - 0.04 * mat[:, 2]}
        where = {}
        for name, point in dots.items():
            frame = torch.zeros(1, 3, 224, 416)
            u, v = kin.project(point[None], cam)[0]
            frame[0, :, int(v), int(u)] = 1.0  # pixel (int(v), int(u)) covers [u, u + 1) around its centre + 0.5
            out = crop(frame, geo, config.size)[0, 0]
            iy, ix = divmod(int(out.argmax()), config.size)
            where[name] = (ix - config.size / 2 + 0.5, iy - config.size / 2 + 0.5)  # crop pixels from the centre
        assert np.hypot(*where["centre"]) < 2.0, where
        assert abs(where["finger"][1]) < 2.0 and abs(where["finger"][0]) > 3.0, where
        edge_on = abs(geo.view[0, 2]) < 0.2
        assert where["hand"][1] < (1.0 if edge_on else -3.0), (t, where)
        assert edge_on == (t == 20), geo.view


def test_trajectory_actions_follow_the_dataset_convention():
    from h2r_bench.envs.geometry import quat_from_mat, rot_z, rotvec_from_mat
    from h2r_bench.envs.robot import DOWN
    from h2r_bench.policy.estimator import CLOSE_BELOW, Trajectory

    yaw = np.array([0.0, 0.3])
    pos = np.array([[-0.1, 0.0, 0.95], [0.0, 0.1, 0.85]])
    traj = Trajectory(pos=pos, yaw=yaw, quat=np.stack([quat_from_mat(rot_z(y) @ DOWN) for y in yaw]),
                      opening=np.array([0.08, CLOSE_BELOW - 0.01]))
    actions = traj.actions()
    np.testing.assert_allclose(actions[:, :3], pos)
    np.testing.assert_allclose(actions[0, 3:6], rotvec_from_mat(DOWN))  # the rest posture's orientation
    assert actions[:, 6].tolist() == [0.0, 1.0]
    assert np.linalg.norm(actions[1, 3:6]) == pytest.approx(np.pi, abs=1e-6)  # top-down grasps turn by a half turn


def test_weights_round_trip_and_bad_files(tmp_path):
    from h2r_bench.dataset.loader import PairedClipDataset
    from h2r_bench.policy.estimator import load_estimator
    from h2r_bench.policy.net import prepare

    path = _random_weights(tmp_path / "w.safetensors")
    est = load_estimator(path)
    cid = PairedClipDataset(TINY).clip_ids[0]
    video = np.random.default_rng(0).integers(0, 255, (5, 224, 416, 3), dtype=np.uint8)
    frames = prepare(video, est.net.config)
    np.testing.assert_allclose(est.keypoints(frames)[0], load_estimator(path).keypoints(frames)[0], rtol=1e-6)
    traj = est.estimate(video, _tiny_labels(cid)["camera_poses"][:5])
    assert traj.pos.shape == (5, 3) and traj.quat.shape == (5, 4) and np.all((traj.opening >= 0) & (traj.opening <= 0.08))
    assert est.info()["camera"] == "fixed"
    with pytest.raises(ValueError, match="5 frames but 3 camera poses"):
        est.estimate(video, _tiny_labels(cid)["camera_poses"][:3])
    with pytest.raises(WeightsUnavailableError, match="policy.train"):
        load_estimator(tmp_path / "missing.safetensors")
    from safetensors.numpy import save_file

    save_file({"x": np.zeros(2, np.float32)}, str(tmp_path / "other.safetensors"))
    with pytest.raises(H2RError, match="not a pose-estimator weights file"):
        load_estimator(tmp_path / "other.safetensors")
    with pytest.raises(ValueError, match="need 'keypoints'"):
        from h2r_bench.policy.estimator import save_weights

        save_weights(tmp_path / "x.safetensors", {"grip": est.net}, {})
    (tmp_path / "junk.safetensors").write_bytes(b"not safetensors at all")
    with pytest.raises(H2RError, match="junk.safetensors: not a safetensors file"):
        load_estimator(tmp_path / "junk.safetensors")


def test_grip_head_round_trips_and_reads_the_opening(tmp_path):
    from h2r_bench.policy.estimator import load_estimator
    from h2r_bench.policy.grip import crop_geometry, read_openings

    est = load_estimator(_random_grip_weights(tmp_path / "g.safetensors"))
    assert est.grip is not None and "GripNet" in est.info()["opening"] and est.info()["grip_command"] == "random"
    cid = _tiny_ids()[0]
    lab = _tiny_labels(cid)
    video = np.random.default_rng(1).integers(0, 255, (6, 224, 416, 3), dtype=np.uint8)
    traj = est.estimate(video, lab["camera_poses"][:6])
    geo = crop_geometry(est.kinematics, lab["joint_positions"][:6], lab["camera_poses"][:6], est.grip.config)
    direct = read_openings(est.grip, video, geo)
    assert direct.shape == (6,) and np.all((direct > 0) & (direct < 0.08))
    assert np.all((traj.opening > 0) & (traj.opening < 0.08))
    assert "kinematic fit" in load_estimator(_random_weights(tmp_path / "k.safetensors")).info()["opening"]


def _tiny_ids() -> list[str]:
    from h2r_bench.dataset.loader import PairedClipDataset

    return PairedClipDataset(TINY).clip_ids


@pytest.mark.parametrize("camera, split", [("fixed", "sim-h2r"), ("egocentric", "sim-epic")])
def test_shipped_estimator_reads_a_reference_video(camera, split):
    """The shipped weights of each camera rig (trained on <split>/train) read that tiny split's reference videos:
    the grip site to under 3 cm, and the opening to under 5 mm with the gripper command right on 90% of frames."""
    from h2r_bench.dataset.layout import load_clips, load_extras
    from h2r_bench.dataset.loader import PairedClipDataset
    from h2r_bench.policy.estimator import CLOSE_BELOW, SHIPPED, load_estimator

    path = SHIPPED[camera]
    if not path.is_file():
        pytest.fail(f"{path} is missing: it ships with the package")
    assert path.stat().st_size <= 20 * 2**20
    est = load_estimator(camera=camera)
    assert est.camera == camera and est.grip is not None, "the shipped weights carry the grip head"
    from h2r_bench.policy.grip import RIG_CONFIGS

    assert est.grip.config == RIG_CONFIGS[camera]  # what `train_grip` builds for this rig: the file is reproducible
    tiny = TINY.parent.parent / split / "tiny"
    ds = PairedClipDataset(tiny)
    errors, still, opening, agree = [], [], [], []
    for row in load_clips(tiny):
        lab = load_extras(tiny, row["clip_id"], keys=("gripper", "camera_poses", "eef_pose"))
        traj = est.estimate(ds.video(row["clip_id"]), lab["camera_poses"], row["meta"]["camera_fovy"])
        truth = lab["eef_pose"][:, :3]
        errors.append(np.linalg.norm(traj.pos - truth, axis=1).mean())
        still.append(np.linalg.norm(truth[0] - truth, axis=1).mean())  # always answering the start pose
        opening.append(np.abs(traj.opening - lab["gripper"]).mean())
        agree.append(np.mean((traj.opening < CLOSE_BELOW) == (lab["gripper"] < CLOSE_BELOW)))
    assert np.mean(errors) < 0.03, errors  # metres
    assert np.mean(errors) < 0.3 * np.mean(still), (errors, still)
    assert np.mean(opening) < 0.005, opening  # metres; the fit's own opening was off by 6-7 mm
    assert np.mean(agree) > 0.9, agree


def _predictions(tmp_path: Path, clip_ids: list[str]) -> Path:
    from h2r_bench.dataset.loader import PairedClipDataset
    from h2r_bench.predictions import write_prediction

    pred = tmp_path / "run" / "predictions"
    ds = PairedClipDataset(TINY)
    for cid in clip_ids:
        write_prediction(pred, cid, ds.video(cid))
    return pred


def test_execute_writes_rows_summary_and_merges_metrics(tmp_path):
    from h2r_bench.policy.execute import execute, merge_into_metrics
    from h2r_bench.results import load_metrics, write_metrics

    weights = _random_weights(tmp_path / "w.safetensors")
    pred = _predictions(tmp_path, ["sim-h2r-tiny-000000"])
    out = tmp_path / "run"
    summary = execute(pred, "sim-h2r/tiny", out, estimator_path=weights, limit=1, progress=False)
    rows = [json.loads(line) for line in (out / "execute.jsonl").read_text().splitlines()]
    assert [r["clip_id"] for r in rows] == ["sim-h2r-tiny-000000"]
    assert rows[0]["task"] == "pick_place" and isinstance(rows[0]["success"], bool)
    from h2r_bench.policy.execute import followed

    counted = rows[0]["success"] and followed(rows[0])  # a success counts where the Panda followed the video
    assert rows[0]["lag_p90_m"] >= 0
    assert summary["exec_sr"]["value"] == 100.0 * counted and summary["exec_sr"]["n"] == 1
    assert summary["automatic"] and summary["sim_only"] and not summary["merged_into_metrics"]
    assert json.loads((out / "execute.json").read_text())["exec_sr"] == summary["exec_sr"]
    metrics = {"format": "h2r-bench.metrics", "split": "sim-h2r/tiny", "per_clip": [{"clip_id": "sim-h2r-tiny-000000"}],
               "aggregates": {}, "bootstrap": {"num_samples": 1000, "seed": 0, "level": 0.95}}
    write_metrics(metrics, out)
    assert merge_into_metrics(out, rows, summary)
    merged = load_metrics(out)
    assert merged["per_clip"][0]["exec_sr"] == 100.0 * counted
    assert merged["aggregates"]["exec_sr"]["value"] == summary["exec_sr"]["value"]
    assert "sim-only" in merged["aggregates"]["exec_sr"]["note"]


def test_eval_and_execute_share_one_read_of_each_video(tmp_path, monkeypatch):
    """`eval` reads each generated clip's trajectory once (its trajectory metrics); `execute` then reuses that read
    (the content-addressed cache of h2r_bench.policy.reading) instead of running the estimator again."""
    from h2r_bench.evaluate import EvalConfig, evaluate
    from h2r_bench.policy import estimator as estimator_module
    from h2r_bench.policy.execute import execute
    from h2r_bench.splits import resolve_split

    monkeypatch.setenv("H2R_BENCH_CACHE", str(tmp_path / "home"))  # reads by earlier tests of the same videos
    ids = ["sim-h2r-tiny-000000", "sim-h2r-tiny-000001"]
    pred = _predictions(tmp_path, ids)
    calls = []
    original = estimator_module.KeypointEstimator.estimate

    def counting(self, video, *args, **kwargs):
        calls.append(len(video))
        return original(self, video, *args, **kwargs)

    monkeypatch.setattr(estimator_module.KeypointEstimator, "estimate", counting)
    result = evaluate(pred, resolve_split("sim-h2r/tiny"), clip_ids=ids,
                      config=EvalConfig(cache_dir=tmp_path / "cache", progress=False, bootstrap_samples=10))
    assert result["aggregates"]["trajectory_error_cm"]["value"] is not None
    read_in_eval = len(calls)
    assert read_in_eval == 2  # the two predictions; their references are the same frames (one cached read each)
    summary = execute(pred, "sim-h2r/tiny", tmp_path / "run", limit=2, progress=False)
    assert len(calls) == read_in_eval and summary["exec_sr"]["n"] == 2  # no second read


def test_execute_refuses_non_sim_splits_and_other_cameras(tmp_path):
    from h2r_bench.policy.execute import execute

    weights = _random_weights(tmp_path / "w.safetensors", camera="egocentric")
    pred = _predictions(tmp_path, ["sim-h2r-tiny-000000"])
    with pytest.raises(EnvOptionError, match="fixed camera but the estimator"):
        execute(pred, "sim-h2r/tiny", tmp_path / "out", estimator_path=weights, progress=False)
    real = tmp_path / "real"
    shutil.copytree(TINY, real)
    info = real / "h2r_bench" / "info.json"
    info.write_text(info.read_text().replace('"sim-h2r/tiny"', '"h2r/test"'))
    out = subprocess.run([*CLI, "execute", "--pred", str(pred), "--split", str(real)], capture_output=True, text=True)
    assert out.returncode == 2, out.stderr
    assert "exec SR is sim-only" in out.stderr and "Traceback" not in out.stderr


@pytest.mark.slow
def test_run_execute_puts_a_valid_exec_sr_on_the_submission(tmp_path):
    """`run --model ground-truth --execute` on sim-h2r/tiny: exec_sr in metrics.json and a valid submission."""
    out = tmp_path / "gt"
    done = subprocess.run([*CLI, "run", "--model", "ground-truth", "--split", "sim-h2r/tiny", "--out", str(out),
                           "--execute", "--no-progress"], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[-2000:]
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["aggregates"]["exec_sr"]["n"] == 4 and metrics["execution"]["sim_only"] is True
    sub = json.loads((out / "submission.json").read_text())
    assert sub["metrics"]["aggregates"]["exec_sr"] == metrics["aggregates"]["exec_sr"]
    check = subprocess.run([*CLI, "leaderboard", "validate", str(out / "submission.json")], capture_output=True, text=True)
    assert check.returncode == 0, check.stdout + check.stderr


def test_training_both_parts_writes_a_loadable_estimator(tmp_path):
    """The two training commands, a few steps each on the tiny split: keypoints, then the grip head on top of them."""
    import torch

    from h2r_bench.policy import train, train_grip
    from h2r_bench.policy.estimator import load_estimator

    # `main` sets torch's thread count; passing the worker's own keeps later tests' float results as they were
    threads = ["--threads", str(torch.get_num_threads())]

    keypoints, both = tmp_path / "k.safetensors", tmp_path / "kg.safetensors"
    assert train.main(["--split", "sim-h2r/tiny", "--out", str(keypoints), "--steps", "2", "--val-clips", "1",
                       "--batch-size", "4", *threads]) == 0
    assert load_estimator(keypoints).grip is None
    assert train_grip.main(["--split", "sim-h2r/tiny", "--keypoints", str(keypoints), "--out", str(both), "--steps", "3",
                            "--val-clips", "1", "--batch-size", "4", *threads]) == 0
    est = load_estimator(both)
    grip = est.meta["grip"]
    assert est.grip is not None and grip["steps"] == 3 and "train_grip" in grip["command"]
    assert {"opening_mm_mean", "command_agreement"} <= set(grip["val"]) and "opening_mm_mean" in grip["fit_opening_val"]
    assert est.meta["split"] == "sim-h2r/tiny"  # the keypoint net's own record is kept
    joined = tmp_path / "joined.safetensors"  # a grip head joins another keypoint net, scored on its fits, untouched
    assert train_grip.main(["--split", "sim-h2r/tiny", "--keypoints", str(keypoints), "--init", str(both), "--out",
                            str(joined), "--steps", "0", "--val-clips", "1", *threads]) == 0
    again = load_estimator(joined)
    assert again.meta["grip"]["init"]["command"] == grip["command"] and "--init" in again.meta["grip"]["command"]
    for a, b in zip(again.grip.state_dict().values(), est.grip.state_dict().values()):
        assert (a == b).all()
    with pytest.raises(H2RError, match="holds no grip head"):
        train_grip.main(["--split", "sim-h2r/tiny", "--keypoints", str(keypoints), "--init", str(keypoints), "--out",
                         str(joined), "--steps", "0", "--val-clips", "1", *threads])


def test_execute_never_puts_one_runs_exec_sr_on_another_run(tmp_path):
    """`execute --pred runs/gt/predictions --out runs/ch` (issue 23): ch's metrics.json was computed from other videos."""
    from h2r_bench.dataset.loader import PairedClipDataset
    from h2r_bench.policy.execute import execute
    from h2r_bench.predictions import write_prediction
    from h2r_bench.results import write_metrics

    gt = _predictions(tmp_path / "gt", ["sim-h2r-tiny-000000"])
    ch = tmp_path / "ch"
    ds = PairedClipDataset(TINY)
    write_prediction(ch / "predictions", "sim-h2r-tiny-000000", ds.video("sim-h2r-tiny-000000", "observation.images.human"))
    metrics = {"format": "h2r-bench.metrics", "split": "sim-h2r/tiny", "per_clip": [{"clip_id": "sim-h2r-tiny-000000"}],
               "aggregates": {}, "bootstrap": {"num_samples": 1000, "seed": 0, "level": 0.95}}
    write_metrics(metrics, ch)
    before = (ch / "metrics.json").read_bytes()
    with pytest.raises(H2RError, match="differ from those"):
        execute(gt, "sim-h2r/tiny", ch, limit=1, progress=False)
    alone = tmp_path / "alone"  # a metrics.json with no predictions beside it proves nothing either
    write_metrics(metrics, alone)
    with pytest.raises(H2RError, match="no predictions/ beside it"):
        execute(gt, "sim-h2r/tiny", alone, limit=1, progress=False)
    assert (ch / "metrics.json").read_bytes() == before and not (ch / "execute.json").exists()


def test_a_rollout_the_panda_could_not_follow_scores_nothing():
    """issue 28: frames in a random order executed at 12.5% on sim-h2r/test (the gripper jumps about and the
    controller's lag knocked plates into place); exec SR and progress count a rollout only where the video shows a
    robot's motion."""
    from h2r_bench.policy.execute import FOLLOW_TOLERANCE_M, clip_values, summarize

    rows = [{"clip_id": "a", "task": "pull_plate", "success": True, "progress": 100.0, "pose_error_m": 0.002,
             "lag_p90_m": 0.004, "accel_p90_m": 0.02},
            {"clip_id": "b", "task": "pull_plate", "success": True, "progress": 100.0, "pose_error_m": 0.03,
             "lag_p90_m": 0.06, "accel_p90_m": 0.11},
            {"clip_id": "c", "task": "push_box", "success": False, "progress": 40.0, "pose_error_m": 0.002,
             "lag_p90_m": 0.004, "accel_p90_m": 0.02}]
    values = clip_values(rows)
    assert values["exec_sr"].tolist() == [100.0, 0.0, 0.0] and values["exec_progress"].tolist() == [100.0, 0.0, 40.0]
    summary = summarize(rows, {}, "sim-h2r/tiny", num_samples=10)
    assert summary["not_followed"] == 1 and summary["successes_not_followed"] == 1
    assert summary["per_task_sr"] == {"pull_plate": 50.0, "push_box": 0.0}
    assert 0.02 < FOLLOW_TOLERANCE_M < 0.11


def test_a_path_that_jumps_back_and_forth_has_a_large_acceleration():
    from h2r_bench.policy.rollout import path_acceleration

    t = np.linspace(0, 1, 41)[:, None]
    smooth = np.hstack([0.2 * t, 0.1 * t**2, np.zeros_like(t)])
    assert path_acceleration(smooth) < 0.001
    shuffled = smooth[np.random.default_rng(0).permutation(41)]
    assert path_acceleration(shuffled) > 0.05
