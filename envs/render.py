"""Rendering one world state twice: the human video (hand shown, robot hidden) and the robot video.

Both views come from the same offscreen OpenGL context with the same camera; only the visible geom
groups differ, so outside the two embodiments every pixel is identical (no shadows, no reflections,
no anti-aliasing across a hidden body's edge). Masks come from MuJoCo's segmentation pass, decoded
here directly (``mujoco.Renderer``'s own decoding costs more than the pass itself).
"""

from __future__ import annotations

import numpy as np

from h2r_bench.envs.scene import GROUP_HAND, GROUP_ROBOT, LABEL_HAND, LABEL_ROBOT, World
from h2r_bench.protocol import PROTOCOL

EMBODIMENTS = ("human", "robot")


class PairRenderer:
    """One offscreen context per process; ``render(world, embodiment)`` -> (rgb (H, W, 3) uint8, mask (H, W) bool)."""

    def __init__(self, world: World, width: int = PROTOCOL.width, height: int = PROTOCOL.height):
        import atexit

        import mujoco

        self.mj = mujoco
        self.width, self.height = width, height
        self.gl = mujoco.GLContext(width, height)
        # Free the contexts before the interpreter tears EGL down; otherwise GLContext.__del__ prints
        # tracebacks at exit (the renderer is process-wide and never closed by its users).
        atexit.register(self.close)
        self.gl.make_current()
        self.context = mujoco.MjrContext(world.model, mujoco.mjtFontScale.mjFONTSCALE_100)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self.context)
        self.scene = mujoco.MjvScene(world.model, maxgeom=2000)
        self.rect = mujoco.MjrRect(0, 0, width, height)
        self.camera_id = mujoco.mj_name2id(world.model, mujoco.mjtObj.mjOBJ_CAMERA, "view")
        self.camera = mujoco.MjvCamera()
        self.camera.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self.camera.fixedcamid = self.camera_id
        self.options = {}
        for name, group, label in (("human", GROUP_HAND, LABEL_HAND), ("robot", GROUP_ROBOT, LABEL_ROBOT)):
            opt = mujoco.MjvOption()
            opt.geomgroup[:] = 0
            opt.geomgroup[[0, 1, 2, group]] = 1
            opt.sitegroup[:] = 0
            self.options[name] = (opt, label)
        self.labels = world.labels  # geom id -> scene / hand / robot
        self._buffer = np.empty((height, width, 3), np.uint8)

    def set_camera(self, world: World, pos: np.ndarray, mat: np.ndarray, fovy: float) -> None:
        """Place the model's "view" camera (takes effect at the next ``mj_camlight``)."""
        from h2r_bench.envs.geometry import quat_from_mat

        m = world.model
        m.cam_pos[self.camera_id] = pos
        m.cam_quat[self.camera_id] = quat_from_mat(mat)
        m.cam_fovy[self.camera_id] = fovy

    def _draw(self, segment: bool) -> np.ndarray:
        mj, flags = self.mj, self.scene.flags
        flags[mj.mjtRndFlag.mjRND_SEGMENT] = segment
        flags[mj.mjtRndFlag.mjRND_IDCOLOR] = segment
        mj.mjr_render(self.rect, self.scene, self.context)
        mj.mjr_readPixels(self._buffer, None, self.rect, self.context)
        return self._buffer[::-1]  # OpenGL rows run bottom-up

    def render(self, world: World, embodiment: str, with_mask: bool = True) -> tuple[np.ndarray, np.ndarray | None]:
        """Render the current ``world.data`` (kinematics and camera already computed)."""
        mj = self.mj
        opt, label = self.options[embodiment]
        self.gl.make_current()
        mj.mjv_updateScene(world.model, world.data, opt, None, self.camera, mj.mjtCatBit.mjCAT_ALL, self.scene)
        rgb = self._draw(segment=False).copy()
        if not with_mask:
            return rgb, None
        # segid + 1 is written as a 24-bit colour; map it to "this embodiment or not".
        is_label = np.zeros(self.scene.ngeom + 1, dtype=bool)
        for i in range(self.scene.ngeom):
            g = self.scene.geoms[i]
            if g.objtype == mj.mjtObj.mjOBJ_GEOM and g.segid >= 0:
                is_label[g.segid + 1] = self.labels[g.objid] == label
        seg = self._draw(segment=True).astype(np.int32)
        segid = seg[..., 0] | (seg[..., 1] << 8) | (seg[..., 2] << 16)
        return rgb, is_label[np.minimum(segid, len(is_label) - 1)]

    def close(self) -> None:
        """Free the MuJoCo and GL contexts (idempotent; also run at interpreter exit)."""
        context, gl = getattr(self, "context", None), getattr(self, "gl", None)
        self.context = self.gl = None
        if context is not None:
            context.free()
        if gl is not None:
            gl.free()
