"""Stage 6, render + composite: the tracked arms rendered alone with the clip's camera, pasted over the
inpainted frames through MuJoCo's segmentation mask of the robot. Two arms are layered by depth;
their links' closest approach is measured to count frames where the arms collide.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from h2r_bench.calibration import Calibration

ARM_LINKS = tuple(f"robot0_link{i}" for i in range(1, 8)) + ("gripper0_right_gripper",)
COLLISION_DISTANCE = 0.10  # m between link origins of two arms: treated as colliding


@dataclass
class Composite:
    frames: np.ndarray  # (T, H, W, 3) uint8
    robot_mask: np.ndarray  # (T, H, W) bool
    arms_colliding: np.ndarray  # (T,) bool


def render_arms(world, arms: list[tuple[np.ndarray, object]], calib: Calibration, background: np.ndarray,
                pedestal: bool, occlude_counter: bool = False) -> Composite:
    """``arms``: (base pose (7,), ArmRun) pairs; ``background``: the inpainted frames.

    ``occlude_counter``: the clip is filmed in the sim kitchen, whose counter hides the arm's lower part.
    """
    from h2r_bench.envs.robot_render import counter_depth, render_robot, robot_base_at, robot_only_renderer

    renderer = robot_only_renderer(world)
    num = len(background)
    cam_pos, cam_mat = calib.mujoco_poses(num)
    fovy = calib.fovy_deg
    out = background.copy()
    robot_mask = np.zeros(background.shape[:3], bool)
    depth_best = np.full(background.shape[:3], np.inf, np.float32)
    links = np.zeros((len(arms), num, len(ARM_LINKS), 3))
    link_ids = [world.body_id(n) for n in ARM_LINKS]
    two = len(arms) > 1
    poses = calib.poses(num)
    occluder = None
    if occlude_counter:
        still = calib.is_still()
        occluder = [counter_depth(poses[0 if still else t], calib.fx, calib.fy, calib.cx, calib.cy, calib.width,
                                  calib.height) for t in range(1 if still else num)]
    for a, (base, run) in enumerate(arms):
        with robot_base_at(world, base, pedestal):
            for t in range(num):
                rgb, mask, depth = render_robot(world, renderer, run.joints[t], run.opening[t], cam_pos[t], cam_mat[t], fovy,
                                                with_depth=two or occluder is not None)
                links[a, t] = world.data.xpos[link_ids]
                if occluder is not None:
                    mask = mask & (depth < occluder[min(t, len(occluder) - 1)])
                if two:
                    mask = mask & (depth < depth_best[t])
                    depth_best[t][mask] = depth[mask]
                out[t][mask] = rgb[mask]
                robot_mask[t] |= mask
    colliding = np.zeros(num, bool)
    if two:
        gaps = np.linalg.norm(links[0][:, :, None] - links[1][:, None], axis=-1).min(axis=(1, 2))
        colliding = gaps < COLLISION_DISTANCE
    return Composite(out, robot_mask, colliding)
