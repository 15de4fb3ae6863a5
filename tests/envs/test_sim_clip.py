"""One rendered clip per camera rig: protocol, pairing, masks, keypoints, grasp, success, determinism."""

from __future__ import annotations

import json

import numpy as np
import pytest

from h2r_bench.envs.hand import FINGERTIPS
from h2r_bench.envs.scene import OBJECTS, PLATE_HALF_HEIGHT, PLATE_RADIUS
from h2r_bench.envs.tasks import TASKS
from h2r_bench.protocol import PROTOCOL

CLIPS = ("fixed_clip", "ego_clip")


@pytest.fixture(params=CLIPS)
def clip(request):
    return request.getfixturevalue(request.param)


def test_protocol_shapes_and_meta(clip):
    clip.validate()
    t = PROTOCOL.num_frames
    assert clip.human.shape == clip.robot.shape == (t, 224, 416, 3)
    assert clip.state.shape == (t, 8) and clip.state.dtype == np.float32
    assert clip.action.shape == (t, 7) and clip.action.dtype == np.float32
    assert clip.hand_keypoints.shape == (t, 2, 21, 3)
    assert not clip.hand_keypoints[:, 1].any()  # one hand: slot 1 empty
    assert clip.extras["human_mask"].shape == clip.extras["robot_mask"].shape == (t, 224, 416)
    assert clip.extras["hand_keypoints_2d"].shape == (t, 21, 2)
    assert clip.extras["object_poses"].shape == (t, len(OBJECTS), 7)
    assert clip.extras["joint_positions"].shape == (t, 7)
    json.dumps(clip.meta)  # JSON-serialisable
    meta = clip.meta
    assert meta["source"] == "sim" and meta["success"] is True and meta["hands"] == ["right"]
    assert meta["attempts"] >= 1 and isinstance(meta["seed"], int)
    assert meta["kitchen_id"].startswith("K") and meta["texture_id"].startswith("T") and meta["layout_id"].startswith("L")
    assert clip.task == TASKS[meta["task_name"]].text
    # quaternions are unit and state = eef pose + gripper
    assert np.allclose(np.linalg.norm(clip.state[:, 3:7], axis=1), 1.0, atol=1e-4)
    assert np.allclose(clip.state[:, :7], clip.extras["eef_pose"])


def test_background_identical_outside_embodiments(clip):
    human, robot = clip.human, clip.robot
    hmask, rmask = clip.extras["human_mask"], clip.extras["robot_mask"]
    outside = ~(hmask | rmask)
    differs = np.any(human != robot, axis=-1)
    assert not (differs & outside).any(), f"{int((differs & outside).sum())} background pixels differ"
    # and the two videos really differ where the embodiments are
    assert differs.sum() > 0.5 * (hmask ^ rmask).sum()


def test_hand_and_robot_visible(clip):
    hmask, rmask = clip.extras["human_mask"], clip.extras["robot_mask"]
    assert (hmask.sum(axis=(1, 2)) > 300).all()  # the hand is in every frame
    assert (rmask.sum(axis=(1, 2)) > 1000).all()
    # where the hand is masked, the human video shows skin/sleeve, not the robot video's pixels
    assert np.any(clip.human[hmask] != clip.robot[hmask], axis=-1).mean() > 0.9


def test_keypoints_project_onto_hand(clip):
    kp2d = clip.extras["hand_keypoints_2d"]
    hmask = clip.extras["human_mask"]
    hits, total = 0, 0
    for k in range(PROTOCOL.num_frames):
        for u, v in kp2d[k]:
            x, y = int(u), int(v)
            if 0 <= x < 416 and 0 <= y < 224:
                total += 1
                hits += hmask[k, max(0, y - 3) : y + 4, max(0, x - 3) : x + 4].any()
    assert total > 0.8 * 21 * PROTOCOL.num_frames  # the hand stays in view
    assert hits > 0.8 * total  # keypoints land on the rendered hand (some are occluded by the object)


def test_keypoint_geometry(clip):
    kp = clip.hand_keypoints[:, 0]
    wrist = kp[:, 0]
    bone = np.linalg.norm(kp[:, 9] - wrist, axis=1)  # wrist to middle MCP: the palm
    assert np.allclose(bone, bone[0], atol=1e-4) and 0.07 < bone[0] < 0.12
    for tip in FINGERTIPS:
        seg = np.linalg.norm(kp[:, tip] - kp[:, tip - 1], axis=1)
        assert (seg > 0.01).all() and (seg < 0.05).all()


def _tip_to_object(clip, obj_index: int) -> np.ndarray:
    kp = clip.hand_keypoints[:, 0]
    centre = clip.extras["object_poses"][:, obj_index, :3]
    return np.linalg.norm(kp[:, list(FINGERTIPS)] - centre[:, None], axis=2).mean(axis=1)


def test_fingers_close_on_object(clip):
    task = TASKS[clip.meta["task_name"]]
    obj = OBJECTS.index(task.obj)
    times = np.arange(PROTOCOL.num_frames) / PROTOCOL.fps
    contact = int(np.searchsorted(times, task.phases.contact))
    grasped = int(np.searchsorted(times, task.phases.grasped))
    dist = _tip_to_object(clip, obj)
    assert dist[grasped] < dist[contact] - 0.005  # fingers close toward the object
    assert dist[grasped] < 0.09
    assert dist[0] > dist[grasped] + 0.1  # the hand started away from it (reaching)


def test_robot_moves_object_like_the_task_says(fixed_clip):
    poses = fixed_clip.extras["object_poses"]
    cube, plate = poses[-1, OBJECTS.index("cube")], poses[-1, OBJECTS.index("plate")]
    assert np.hypot(*(cube[:2] - plate[:2])) < PLATE_RADIUS - 0.03
    assert cube[2] > plate[2] + PLATE_HALF_HEIGHT
    assert np.linalg.norm(poses[0, OBJECTS.index("cube"), :3] - cube[:3]) > 0.1
    # the gripper closed on the cube while carrying it
    times = np.arange(PROTOCOL.num_frames) / PROTOCOL.fps
    mid = int(np.searchsorted(times, 3.0))
    assert fixed_clip.extras["gripper"][mid] < 0.05
    assert np.linalg.norm(fixed_clip.extras["eef_pose"][mid, :3] - poses[mid, OBJECTS.index("cube"), :3]) < 0.03


def test_cup_lifted(ego_clip):
    cup = ego_clip.extras["object_poses"][:, OBJECTS.index("cup")]
    assert cup[-1, 2] - cup[0, 2] > 0.08


def test_egocentric_camera_moves(ego_clip, fixed_clip):
    cams = ego_clip.extras["camera_poses"]
    assert np.linalg.norm(cams[-1] - cams[0]) > 0.02
    assert np.ptp(fixed_clip.extras["camera_poses"], axis=0).max() == 0.0


def test_same_seed_same_clip(fixed_clip):
    from h2r_bench.envs.paired import ClipRecipe, make_clip

    m = fixed_clip.meta
    recipe = ClipRecipe(m["task_name"], m["kitchen_id"], m["lighting_id"], m["camera"], m["seed"])
    again = make_clip(fixed_clip.clip_id, recipe)
    assert np.allclose(again.extras["object_poses"], fixed_clip.extras["object_poses"], atol=1e-5)
    assert np.allclose(again.state, fixed_clip.state, atol=1e-5)
    assert np.allclose(again.hand_keypoints, fixed_clip.hand_keypoints, atol=1e-5)
    for name in ("human", "robot"):
        diff = np.abs(getattr(again, name).astype(np.int16) - getattr(fixed_clip, name))
        assert diff.mean() < 0.5 and (diff > 8).mean() < 0.002, name
