"""Stage 5b, light: which light the pasted arm is rendered under.

The arm must be lit like the scene, or every robot pixel is off in brightness. ``DefaultLight`` uses
the sim's first (neutral) lighting. ``HandLight`` measures the light on the hand itself, by
analysis by synthesis: it re-poses the sim world's hand at the clip's hand pose (privileged:
``hand_root_pose`` + ``hand_joints``) under each lighting of the sim catalogue with a white skin,
fits the skin colour per channel by least squares over the hand's pixels, and keeps the lighting
with the smallest residual. Only ``masquerade-gt-pose`` can use it (it needs the hand's pose).
"""

from __future__ import annotations

import numpy as np

from h2r_bench.calibration import Calibration

PROBE_FRAMES = (8, 20, 32)


def dress(world, lighting: str) -> None:
    """Dress the world with a catalogue lighting (textures and layout do not matter to a robot-only render)."""
    from h2r_bench.envs.catalog import KITCHENS
    from h2r_bench.envs.scene import SceneConfig

    kitchen = KITCHENS[next(iter(KITCHENS))]
    world.configure(SceneConfig(kitchen.id, kitchen.layout, kitchen.textures, lighting))


class DefaultLight:
    name = "default"

    def __call__(self, world, video: np.ndarray, calib: Calibration, privileged: dict | None, hand_mask: np.ndarray) -> str:
        from h2r_bench.envs.catalog import LIGHTINGS

        return next(iter(LIGHTINGS))


class HandLight:
    name = "hand"

    def __call__(self, world, video: np.ndarray, calib: Calibration, privileged: dict | None, hand_mask: np.ndarray) -> str:
        from h2r_bench.envs.catalog import LIGHTINGS
        from h2r_bench.envs.paired import get_renderer
        from h2r_bench.envs.scene import OBJECTS

        if not privileged or "hand_root_pose" not in privileged or "hand_joints" not in privileged:
            return DefaultLight()(world, video, calib, privileged, hand_mask)
        mj, m, d = world.mj, world.model, world.data
        renderer = get_renderer()
        root, joints = np.asarray(privileged["hand_root_pose"]), np.asarray(privileged["hand_joints"])
        frames = [t for t in PROBE_FRAMES if t < len(video) and hand_mask[t].sum() > 100]
        if not frames:
            return DefaultLight()(world, video, calib, privileged, hand_mask)
        cam_pos, cam_mat = calib.mujoco_poses(len(video))
        palm = _hand_hulls(privileged, hand_mask)
        best, best_err = None, np.inf
        for lighting in LIGHTINGS:
            dress(world, lighting)
            world.hand.set_colors(m, (1.0, 1.0, 1.0), (1.0, 1.0, 1.0))
            shade, seen = [], []
            for t in frames:
                mj.mj_resetData(m, d)
                for name in OBJECTS:  # out of the way: only the hand is measured
                    world.set_object_pose(name, np.array([0.0, 0.0, -5.0, 1.0, 0.0, 0.0, 0.0]))
                world.panda.reset(d)
                d.mocap_pos[world.hand.mocap_id] = root[t, :3]
                d.mocap_quat[world.hand.mocap_id] = root[t, 3:7]
                d.qpos[world.hand.qpos_adr] = joints[t]
                renderer.set_camera(world, cam_pos[t], cam_mat[t], calib.fovy_deg)
                mj.mj_kinematics(m, d)
                mj.mj_camlight(m, d)
                rgb, mask = renderer.render(world, "human")
                keep = mask & palm[t]
                shade.append(rgb[keep].astype(np.float64))
                seen.append(video[t][keep].astype(np.float64))
            s, o = np.concatenate(shade), np.concatenate(seen)
            if len(s) < 50:
                continue
            albedo = (s * o).sum(0) / np.maximum((s * s).sum(0), 1e-9)  # per channel
            err = float(np.mean((s * albedo - o) ** 2))
            if err < best_err:
                best, best_err = lighting, err
        return best or DefaultLight()(world, video, calib, privileged, hand_mask)


def _hand_hulls(privileged: dict, hand_mask: np.ndarray) -> np.ndarray:
    """The hand mask cut to the hull of the hand's keypoints (skin, without the sleeve) where 2-D keypoints are given."""
    import cv2

    kp = privileged.get("hand_keypoints_2d")
    if kp is None:
        return hand_mask
    out = np.zeros_like(hand_mask)
    for t in range(len(hand_mask)):
        hull = np.zeros(hand_mask.shape[1:], np.uint8)
        cv2.fillConvexPoly(hull, cv2.convexHull(np.asarray(kp[t], np.float32)).astype(np.int32), 1)
        out[t] = hand_mask[t] & hull.astype(bool)
    return out
