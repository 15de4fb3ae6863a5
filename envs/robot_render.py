"""The Panda alone, posed and rendered from a given camera: what Masquerade pastes over a human video.

It reuses the sim world (``scene.World``, robosuite's Panda with its low-poly meshes) and the
process-wide renderer of ``render.PairRenderer``, with only the robot's geom group visible, and
reads back colour, MuJoCo's segmentation mask of the robot and depth (to layer two arms). The arm's
base is moved to the requested pose for the render and put back afterwards, so the sim builder in
the same process is not disturbed.
"""

from __future__ import annotations

from contextlib import contextmanager

import numpy as np

from h2r_bench.envs.scene import GROUP_ROBOT, LABEL_ROBOT, ROBOT_BASE, World

ROBOT_ONLY = "robot_only"


def robot_only_renderer(world: World):
    """The process-wide ``PairRenderer`` with a view that shows the robot geoms only."""
    import mujoco

    from h2r_bench.envs.paired import get_renderer

    renderer = get_renderer()
    if ROBOT_ONLY not in renderer.options:
        opt = mujoco.MjvOption()
        opt.geomgroup[:] = 0
        opt.geomgroup[GROUP_ROBOT] = 1
        opt.sitegroup[:] = 0
        renderer.options[ROBOT_ONLY] = (opt, LABEL_ROBOT)
    return renderer


@contextmanager
def robot_base_at(world: World, pose: np.ndarray, pedestal: bool):
    """Temporarily move the Panda's base body (and its pedestal, or hide it) to ``pose`` (7,) wxyz."""
    m = world.model
    base = world.body_id("robot0_base")
    ped = world.geom_id("robot_pedestal")
    saved = (m.body_pos[base].copy(), m.body_quat[base].copy(), m.geom_pos[ped].copy())
    pose = np.asarray(pose, dtype=np.float64)
    m.body_pos[base] = pose[:3]
    m.body_quat[base] = pose[3:7] / np.linalg.norm(pose[3:7])
    offset = np.asarray(ROBOT_BASE) - saved[2]  # pedestal centre relative to the default base
    m.geom_pos[ped] = pose[:3] - offset if pedestal else (0.0, 0.0, -10.0)
    try:
        yield
    finally:
        m.body_pos[base], m.body_quat[base], m.geom_pos[ped] = saved


def render_robot(world: World, renderer, joints: np.ndarray, opening: float, cam_pos: np.ndarray, cam_mat: np.ndarray,
                 fovy: float, with_depth: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """(rgb (H, W, 3) uint8, mask (H, W) bool, depth (H, W) metres or None) of the Panda at ``joints``."""
    mj, m, d = world.mj, world.model, world.data
    rig = world.panda
    d.qpos[rig.qpos] = joints
    d.qpos[rig.finger_qpos] = (0.5 * opening, -0.5 * opening)
    world.hand.park(d)
    renderer.set_camera(world, cam_pos, cam_mat, fovy)
    mj.mj_kinematics(m, d)
    mj.mj_camlight(m, d)
    rgb, mask = renderer.render(world, ROBOT_ONLY)
    return rgb, mask, _depth(renderer, m) if with_depth else None


def _depth(renderer, model) -> np.ndarray:
    """Metric depth of the last colour render (OpenGL's non-linear buffer, linearised)."""
    mj = renderer.mj
    flags = renderer.scene.flags
    flags[mj.mjtRndFlag.mjRND_SEGMENT] = False
    flags[mj.mjtRndFlag.mjRND_IDCOLOR] = False
    depth = np.empty((renderer.height, renderer.width), np.float32)
    mj.mjr_render(renderer.rect, renderer.scene, renderer.context)
    mj.mjr_readPixels(None, depth, renderer.rect, renderer.context)
    extent = model.stat.extent
    near, far = model.vis.map.znear * extent, model.vis.map.zfar * extent
    return (near / (1.0 - depth * (1.0 - near / far)))[::-1].copy()


def counter_depth(c2w: np.ndarray, fx: float, fy: float, cx: float, cy: float, width: int, height: int) -> np.ndarray:
    """(H, W) z-depth (m) of the sim kitchen's counter + cabinet block seen from an OpenCV camera, inf where missed.

    The counter is the one piece of the sim world that stands between the camera and the Panda's
    pedestal; it occludes the pasted arm as it occludes the real one.
    """
    from h2r_bench.envs.scene import COUNTER_HALF, COUNTER_TOP

    u, v = np.meshgrid(np.arange(width) + 0.5, np.arange(height) + 0.5)
    rays = np.stack([(u - cx) / fx, (v - cy) / fy, np.ones_like(u)], axis=-1) @ c2w[:3, :3].T
    origin = c2w[:3, 3]
    lo = np.array([-COUNTER_HALF[0], -COUNTER_HALF[1], 0.0])
    hi = np.array([COUNTER_HALF[0], COUNTER_HALF[1], COUNTER_TOP])
    with np.errstate(divide="ignore", invalid="ignore"):
        t1, t2 = (lo - origin) / rays, (hi - origin) / rays
    near = np.nanmax(np.minimum(t1, t2), axis=-1)
    far = np.nanmin(np.maximum(t1, t2), axis=-1)
    hit = (far >= near) & (far > 0)
    return np.where(hit, np.maximum(near, 0.0), np.inf).astype(np.float32)
