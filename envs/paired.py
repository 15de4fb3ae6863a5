"""One paired clip: dress the scene, run the robot physically, pose the hand on the same object path,
render both videos with their masks and keypoints.

Everything random about a clip is drawn from one ``numpy`` generator seeded with the clip's seed,
in a fixed order, so a recipe (task, kitchen, lighting, camera, seed) always gives the same clip.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from h2r_bench.dataset.record import PairedClip
from h2r_bench.envs import camera as camera_mod
from h2r_bench.envs.catalog import KITCHENS, LAYOUTS
from h2r_bench.envs.hand import KEYPOINT_NAMES, HandPose
from h2r_bench.envs.human import hand_trajectory
from h2r_bench.envs.render import PairRenderer
from h2r_bench.envs.robot import RobotRun, run_plan
from h2r_bench.envs.scene import OBJECTS, SceneConfig, World, get_world
from h2r_bench.envs.tasks import TASKS, initial_poses
from h2r_bench.protocol import PROTOCOL

STATE_NAMES = ("eef_x", "eef_y", "eef_z", "eef_qw", "eef_qx", "eef_qy", "eef_qz", "gripper_opening")
ACTION_NAMES = ("target_x", "target_y", "target_z", "target_rx", "target_ry", "target_rz", "gripper_close")


@dataclass(frozen=True)
class ClipRecipe:
    """What determines a sim clip (with the seed, everything else is drawn deterministically)."""

    task: str
    kitchen: str
    lighting: str
    camera: str  # "fixed" | "egocentric"
    seed: int


@dataclass
class Simulation:
    """The physics half of a clip: dressed scene, start poses, the robot run, the success label."""

    recipe: ClipRecipe
    scene: SceneConfig
    start: dict[str, np.ndarray]
    run: RobotRun
    success: bool

    def object_traj(self, world: World, name: str) -> np.ndarray:
        a = world.object_qpos[name]
        return self.run.qpos[:, a : a + 7]


def dress(recipe: ClipRecipe, world: World) -> tuple[SceneConfig, dict[str, np.ndarray], np.ndarray]:
    """Dress ``world`` for ``recipe`` with the robot at rest: (scene, object start poses, grip-site home)."""
    mj, m, d = world.mj, world.model, world.data
    rng = np.random.default_rng(recipe.seed)
    scene = SceneConfig.sample(rng, recipe.kitchen, recipe.lighting)
    world.configure(scene)
    mj.mj_resetData(m, d)
    world.hand.park(d)
    world.panda.reset(d)
    start = initial_poses(TASKS[recipe.task], rng, LAYOUTS[KITCHENS[recipe.kitchen].layout])
    for name, pose in start.items():
        world.set_object_pose(name, pose)
    mj.mj_forward(m, d)
    return scene, start, world.panda.eef(d)[0]


def simulate(recipe: ClipRecipe, world: World | None = None) -> Simulation:
    """Dress the world for ``recipe`` and run the robot's plan; returns the run and its success label."""
    world = world or get_world()
    m = world.model
    task = TASKS[recipe.task]
    scene, start, home = dress(recipe, world)
    plan = task.plan(start, home)
    steps = round(1.0 / (PROTOCOL.fps * m.opt.timestep))
    run = run_plan(world, plan, PROTOCOL.num_frames, steps)
    end = {n: run.qpos[-1][world.object_qpos[n] : world.object_qpos[n] + 7] for n in OBJECTS}
    ok = bool(task.success(start, end)) and bool(np.all(np.isfinite(run.qpos)))
    return Simulation(recipe, scene, start, run, ok)


def render_pair(sim: Simulation, world: World | None = None, renderer: PairRenderer | None = None) -> dict[str, Any]:
    """Pose the hand along the simulated object path and render both videos; returns the arrays."""
    world = world or get_world()
    renderer = renderer or get_renderer()
    mj, m, d = world.mj, world.model, world.data
    task = TASKS[sim.recipe.task]
    world.configure(sim.scene)  # the same dress even if another clip ran in between
    num = PROTOCOL.num_frames
    times = np.arange(num) / PROTOCOL.fps
    obj_traj = sim.object_traj(world, task.obj)
    d.qpos[:] = sim.run.qpos[0]
    hand_poses: list[HandPose] = hand_trajectory(world, task, obj_traj, times)
    wrists = np.array([p.wrist_pos for p in hand_poses])
    cam_rng = np.random.default_rng([sim.recipe.seed, 1])  # apart from the scene's draws
    if sim.recipe.camera == "fixed":
        track = camera_mod.fixed_track(cam_rng, num)
    else:
        track = camera_mod.ego_track(cam_rng, 0.5 * wrists + 0.5 * obj_traj[:, :3], PROTOCOL.fps)
    h, w = PROTOCOL.height, PROTOCOL.width
    out = {
        "human": np.empty((num, h, w, 3), np.uint8),
        "robot": np.empty((num, h, w, 3), np.uint8),
        "human_mask": np.empty((num, h, w), bool),
        "robot_mask": np.empty((num, h, w), bool),
        "keypoints": np.empty((num, 21, 3), np.float32),
        "hand_root": np.empty((num, 7), np.float32),
        "hand_joints": np.empty((num, len(hand_poses[0].joints())), np.float32),
    }
    for k in range(num):
        d.qpos[:] = sim.run.qpos[k]
        world.hand.apply(d, hand_poses[k])
        renderer.set_camera(world, track.pos[k], track.mat[k], track.fovy)
        mj.mj_kinematics(m, d)
        mj.mj_camlight(m, d)
        out["human"][k], out["human_mask"][k] = renderer.render(world, "human")
        out["robot"][k], out["robot_mask"][k] = renderer.render(world, "robot")
        out["keypoints"][k] = world.hand.keypoints(d)
        out["hand_root"][k] = np.concatenate([d.mocap_pos[world.hand.mocap_id], d.mocap_quat[world.hand.mocap_id]])
        out["hand_joints"][k] = hand_poses[k].joints()
    out["keypoints_2d"] = camera_mod.project(out["keypoints"], track.pos[:, None], track.mat[:, None], track.fovy, w, h).astype(np.float32)
    out["camera"] = track
    return out


def make_clip(clip_id: str, recipe: ClipRecipe, meta: dict[str, Any] | None = None, sim: Simulation | None = None) -> PairedClip:
    """The :class:`PairedClip` of ``recipe`` (simulates it unless ``sim`` is given; check ``meta['success']``)."""
    world = get_world()
    sim = sim or simulate(recipe, world)
    arrays = render_pair(sim, world)
    task = TASKS[recipe.task]
    run = sim.run
    state = np.concatenate([run.eef_pos, run.eef_quat, run.gripper[:, None]], axis=1).astype(np.float32)
    keypoints = np.zeros((PROTOCOL.num_frames, 2, 21, 3), np.float32)
    keypoints[:, 0] = arrays["keypoints"]
    object_poses = np.stack([sim.object_traj(world, n) for n in OBJECTS], axis=1).astype(np.float32)
    scene = sim.scene
    info = {
        "source": "sim",
        "task_name": task.name,
        "object": task.obj,
        "kitchen_id": scene.kitchen,
        "scene_id": scene.kitchen,
        "layout_id": scene.layout,
        "texture_id": scene.textures,
        "lighting_id": scene.lighting,
        "camera": recipe.camera,
        "camera_fovy": float(arrays["camera"].fovy),
        "seed": int(recipe.seed),
        "success": bool(sim.success),
        "hands": ["right"],
        "skin_tone": int(scene.skin_tone),
        "object_names": list(OBJECTS),
        "keypoint_names": list(KEYPOINT_NAMES),
        "state_names": list(STATE_NAMES),
        "action_names": list(ACTION_NAMES),
        "quaternion_order": "wxyz",
        "phases": {k: float(v) for k, v in vars(task.phases).items()},
    }
    info.update(meta or {})
    extras = {
        "human_mask": arrays["human_mask"],
        "robot_mask": arrays["robot_mask"],
        "hand_keypoints_2d": arrays["keypoints_2d"],
        "hand_root_pose": arrays["hand_root"],
        "hand_joints": arrays["hand_joints"],
        "object_poses": object_poses,
        "joint_positions": run.joints.astype(np.float32),
        "eef_pose": np.concatenate([run.eef_pos, run.eef_quat], axis=1).astype(np.float32),
        "gripper": run.gripper.astype(np.float32),
        "camera_poses": arrays["camera"].as_array(),
    }
    return PairedClip(
        clip_id=clip_id,
        task=task.text,
        human=arrays["human"],
        robot=arrays["robot"],
        state=state,
        action=run.command.astype(np.float32),
        hand_keypoints=keypoints,
        meta=info,
        extras=extras,
    )


_RENDERER: PairRenderer | None = None


def get_renderer() -> PairRenderer:
    """The process-wide renderer of the process-wide world."""
    global _RENDERER
    if _RENDERER is None:
        _RENDERER = PairRenderer(get_world())
    return _RENDERER
