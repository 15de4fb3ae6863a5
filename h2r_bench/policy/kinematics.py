"""The Panda's keypoints, their projection, and the kinematic fit that turns 2-D keypoints into a pose.

The estimator does what DREAM (Lee et al., 2020) does for camera-to-robot pose, the other way round:
the camera is known (each sim clip stores its poses) and the joint angles are not. A network finds
``KEYPOINTS`` (points along the arm and on the gripper) in the image; `PandaKinematics.fit` then finds
the joint angles and finger opening whose forward kinematics project onto them (Levenberg-Marquardt on
the pixel residuals, Huber-weighted, warm-started from the previous frame and pulled gently toward it).
Depth, which a single small gripper hardly shows, comes from the whole arm: the base is fixed, so the
shoulder, elbow and wrist pin the grip site in 3-D. The result is always a pose the Panda can take.

The kinematics are the sim world's Panda compiled alone (:func:`panda_model`: the same parts and compiler as the
world, without the kitchen), so reading a video holds neither the kitchen's textures nor robosuite.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

import numpy as np

from h2r_bench.calibration import camera_from_row  # a clip's stored camera row (12) -> (pos, mat)

# Bodies (and one site) whose origins are distinct points on the arm and gripper, base to fingertips.
KEYPOINTS = ("robot0_link2", "robot0_link3", "robot0_link4", "robot0_link5", "robot0_link7", "robot0_right_hand",
             "gripper0_grip_site", "gripper0_finger_joint1_tip", "gripper0_finger_joint2_tip",
             "gripper0_ee_x", "gripper0_ee_y", "gripper0_ee_z")
OPENING_MAX = 0.08  # m between the fingers (each finger joint 0 .. 0.04)
# The two fingertips look alike: the fit matches the observed pair to the model's either way round.
FINGERTIPS = (KEYPOINTS.index("gripper0_finger_joint1_tip"), KEYPOINTS.index("gripper0_finger_joint2_tip"))


def _match_fingertips(projected: np.ndarray, uv: np.ndarray, w: np.ndarray) -> bool:
    """Swap the observed fingertips (rows of ``uv`` and ``w``, in place) when that fits ``projected`` better."""
    a, b = FINGERTIPS
    keep = w[a] * np.sum((projected[a] - uv[a]) ** 2) + w[b] * np.sum((projected[b] - uv[b]) ** 2)
    swap = w[b] * np.sum((projected[a] - uv[b]) ** 2) + w[a] * np.sum((projected[b] - uv[a]) ** 2)
    if swap < keep:
        uv[[a, b]], w[[a, b]] = uv[[b, a]], w[[b, a]]
        return True
    return False


def grip_yaw(mat: np.ndarray) -> float:
    """Yaw (rad) of a grip-site orientation pointing down: ``mat = rot_z(yaw) @ DOWN``."""
    from h2r_bench.envs.robot import DOWN

    r = mat @ DOWN.T
    return float(np.arctan2(r[1, 0], r[0, 0]))


def grip_yaws(quat: np.ndarray) -> np.ndarray:
    """`grip_yaw` of grip-site quaternions (T, 4 wxyz)."""
    from h2r_bench.envs.geometry import mat_from_quat

    return np.array([grip_yaw(mat_from_quat(q)) for q in quat])


def build_panda_xml() -> str:
    """The MJCF of the sim world's Panda alone: the world's own parts (`h2r_bench.envs.scene`: robosuite's Panda and
    gripper, low-poly visual meshes, on its base) under the world's compiler settings, without the kitchen."""
    import xml.etree.ElementTree as ET

    from h2r_bench.envs.scene import panda_parts  # the parts build_world_xml puts in the world

    assets, actuators, robot_bodies = panda_parts()
    root = ET.fromstring('<mujoco model="h2r_panda"><compiler angle="radian" autolimits="true"/>'
                         "<asset/><worldbody/><actuator/></mujoco>")
    for parent, children in (("asset", assets), ("worldbody", robot_bodies), ("actuator", actuators)):
        root.find(parent).extend(children)
    return ET.tostring(root, encoding="unicode")


def panda_xml_key() -> str:
    """sha256 of what :func:`build_panda_xml` reads, found without importing robosuite: this module, the world's
    source and base, its low-poly meshes and robosuite's Panda and gripper MJCF (their bytes), robosuite's Panda
    meshes (name, size, modification time: 37 MB), the robosuite and MuJoCo versions."""
    import hashlib
    import importlib.metadata
    import importlib.util
    from pathlib import Path

    import mujoco

    from h2r_bench import calibration  # the Panda's base
    from h2r_bench.envs import scene

    suite = Path(importlib.util.find_spec("robosuite").submodule_search_locations[0]) / "models" / "assets"
    sources = [Path(__file__), Path(scene.__file__), Path(calibration.__file__),
               *sorted(scene.LOWPOLY_DIR.glob("*.obj")), suite / "grippers" / "panda_gripper.xml",
               suite / "robots" / "panda" / "robot.xml"]
    digest = hashlib.sha256(f"{mujoco.__version__}|{importlib.metadata.version('robosuite')}".encode())
    for path in sources:
        digest.update(f"|{path.name}|".encode() + path.read_bytes())
    for path in sorted((suite / "robots" / "panda").rglob("*")):
        if path.is_file() and path.name != "robot.xml":
            stat = path.stat()
            digest.update(f"|{path.relative_to(suite)}|{stat.st_size}|{stat.st_mtime_ns}".encode())
    return digest.hexdigest()


_PANDA = None
_PANDA_LOCK = threading.Lock()  # prefetch workers build their estimators at once


def panda_model():
    """The process-wide ``mujoco.MjModel`` of :func:`build_panda_xml`.

    Compiled once per machine and kept as MuJoCo's own binary model (``<cache home>/models/panda-<key>.mjb``, the key
    :func:`panda_xml_key`: a changed source, mesh, robosuite or MuJoCo compiles it again), so that a process that
    only reads videos does not import robosuite (~145 MB, ~1 s). The Panda's joints, bodies and sites carry the world's
    names; its forward kinematics and point Jacobians equal the world's bit for bit (tests/policy)."""
    global _PANDA
    with _PANDA_LOCK:
        if _PANDA is None:
            _PANDA = _load_or_compile_panda()
    return _PANDA


def _load_or_compile_panda():
    import os
    import warnings

    import mujoco

    from h2r_bench.splits import cache_home

    path = cache_home() / "models" / f"panda-{panda_xml_key()[:32]}.mjb"
    if path.is_file():
        try:
            return mujoco.MjModel.from_binary_path(str(path))
        except ValueError as err:  # a damaged file: compiled again and replaced
            warnings.warn(f"{path}: unreadable compiled Panda ({err}); compiling it again", stacklevel=3)
    model = mujoco.MjModel.from_xml_string(build_panda_xml())
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        mujoco.mj_saveModel(model, str(tmp), None)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return model


@dataclass
class Fit:
    """One frame's fit: joint angles, opening (m), grip-site position and 3x3 orientation, mean pixel error."""

    q: np.ndarray
    opening: float
    pos: np.ndarray
    mat: np.ndarray
    error_px: float


class PandaKinematics:
    """Forward kinematics of the sim Panda's keypoints, projection into a clip's camera, and the inverse fit."""

    def __init__(self, width: int = 416, height: int = 224, fovy: float | None = None, model=None):
        """``model``: a MuJoCo model holding the sim Panda (default: the Panda alone, :func:`panda_model`)."""
        import mujoco

        from h2r_bench.envs.camera import FIXED_FOVY
        from h2r_bench.envs.robot import PandaRig

        self.mj = mujoco
        self.model = panda_model() if model is None else model
        self.rig = PandaRig(self.model)
        self.data = mujoco.MjData(self.model)
        self.width, self.height = width, height
        self.fovy = FIXED_FOVY if fovy is None else fovy
        self._points = []
        for name in KEYPOINTS:
            site = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, name)
            if site >= 0:
                self._points.append(("site", site))
            else:
                body = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, name)
                if body < 0:
                    raise KeyError(f"keypoint {name!r} is neither a site nor a body of the sim world")
                self._points.append(("body", body))

    def points(self, q: np.ndarray, opening: float) -> np.ndarray:
        """World positions (K, 3) of ``KEYPOINTS`` for joint angles ``q`` (7) and finger ``opening`` (m)."""
        d = self.data
        d.qpos[self.rig.qpos] = q
        half = float(np.clip(opening, 0.0, OPENING_MAX)) / 2
        d.qpos[self.rig.finger_qpos] = (half, -half)
        self.mj.mj_kinematics(self.model, d)
        return np.stack([d.site_xpos[i] if kind == "site" else d.xpos[i] for kind, i in self._points])

    def grip(self) -> tuple[np.ndarray, np.ndarray]:
        """Grip-site position and orientation of the last `points` call."""
        return self.rig.eef(self.data)

    def project(self, points: np.ndarray, camera_pose: np.ndarray) -> np.ndarray:
        """Pixel coordinates (K, 2) of world ``points`` (K, 3) in the camera of one stored camera row."""
        from h2r_bench.envs.camera import project

        pos, mat = camera_from_row(camera_pose)
        return project(points, pos, mat, self.fovy, self.width, self.height)

    def keypoints_2d(self, q: np.ndarray, opening: float, camera_pose: np.ndarray) -> np.ndarray:
        return self.project(self.points(q, opening), camera_pose)

    def keypoints_2d_jacobian(self, x: np.ndarray, camera_pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pixel keypoints (2K,) of ``x`` = (7 joint angles, 10 x opening) and their analytic Jacobian (2K, 8):
        MuJoCo's point Jacobians (``mj_jacSite`` / ``mj_jacBody``) chained with the pinhole projection's."""
        mj, m, d = self.mj, self.model, self.data
        pts = self.points(x[:7], x[7] / 10)
        mj.mj_comPos(m, d)
        pos, mat = camera_from_row(camera_pose)
        cam = (pts - pos) @ mat  # camera frame: x right, y up, looking along -z
        focal = 0.5 * self.height / np.tan(np.deg2rad(self.fovy) / 2)
        depth = np.maximum(-cam[:, 2], 1e-6)
        uv = np.stack([0.5 * self.width + focal * cam[:, 0] / depth, 0.5 * self.height - focal * cam[:, 1] / depth], 1)
        jacp = np.empty((3, m.nv))
        arm, (f1, f2) = self.rig.dof, self.rig.finger_dof
        jac = np.empty((2 * len(pts), len(x)))
        for k, (kind, i) in enumerate(self._points):
            (mj.mj_jacSite if kind == "site" else mj.mj_jacBody)(m, d, jacp, None, i)
            dp = np.concatenate([jacp[:, arm], (jacp[:, f1:f1 + 1] - jacp[:, f2:f2 + 1]) / 20.0], 1)  # (3, 8)
            dcam = mat.T @ dp
            z = depth[k]
            jac[2 * k] = focal * (dcam[0] / z + cam[k, 0] * dcam[2] / z**2)
            jac[2 * k + 1] = -focal * (dcam[1] / z + cam[k, 1] * dcam[2] / z**2)
        return uv.reshape(-1), jac  # at the opening's limits: the derivative from inside (the fit clips to them)

    def fit(self, uv: np.ndarray, camera_pose: np.ndarray, q0: np.ndarray, opening0: float,
            weights: np.ndarray | None = None, prior: float = 0.5, iterations: int = 12, huber_px: float = 4.0) -> Fit:
        """Joint angles and opening whose keypoints project onto ``uv`` (K, 2) px, starting from ``q0``.

        Minimises sum_k w_k rho(|proj_k(q, o) - uv_k|) + prior * |(q, 10 o) - (q0, 10 o0)|^2 (pixels^2
        per radian^2; the prior keeps redundant joints where they were), rho the Huber loss, by damped
        Gauss-Newton with the analytic Jacobian (`keypoints_2d_jacobian`), inside the joint limits. The observed
        fingertips are matched to the model's either way round (`FINGERTIPS`), re-decided at every iteration.
        """
        x = np.concatenate([np.asarray(q0, dtype=np.float64), [float(opening0) * 10]])
        x0 = x.copy()
        uv = np.array(uv, dtype=np.float64)  # copies: the fingertip matching may swap rows
        w = np.ones(len(uv)) if weights is None else np.array(weights, dtype=np.float64)
        lower = np.concatenate([self.rig.lower, [0.0]])
        upper = np.concatenate([self.rig.upper, [OPENING_MAX * 10]])

        def residual(v):
            return (self.keypoints_2d(v[:7], v[7] / 10, camera_pose) - uv).reshape(-1)

        def residual_and_jacobian(v):
            proj, jac = self.keypoints_2d_jacobian(v, camera_pose)
            return proj - uv.reshape(-1), jac

        def cost(v, res, wr):
            return float(np.sum(wr * res**2) + prior * np.sum((v - x0) ** 2))

        lam = 1e-2
        r, jac = residual_and_jacobian(x)
        for _ in range(iterations):
            if _match_fingertips(r.reshape(-1, 2) + uv, uv, w):
                r, jac = residual_and_jacobian(x)
            dist = np.linalg.norm(r.reshape(-1, 2), axis=1)
            robust = np.where(dist <= huber_px, 1.0, huber_px / np.maximum(dist, 1e-9))
            wr = np.repeat(w * robust, 2)
            h = jac.T @ (wr[:, None] * jac) + prior * np.eye(len(x))
            g = jac.T @ (wr * r) + prior * (x - x0)
            dx = -np.linalg.solve(h + lam * np.diag(np.diag(h) + 1e-9), g)
            cand = np.clip(x + dx, lower, upper)
            r_cand, jac_cand = residual_and_jacobian(cand)
            if cost(cand, r_cand, wr) < cost(x, r, wr):
                x, r, jac, lam = cand, r_cand, jac_cand, max(lam / 3, 1e-6)
                if np.max(np.abs(dx)) < 1e-5:
                    break
            else:
                lam *= 5
        self.points(x[:7], x[7] / 10)
        pos, mat = self.grip()
        return Fit(x[:7].copy(), float(x[7] / 10), pos, mat, float(np.mean(np.linalg.norm(r.reshape(-1, 2), axis=1))))
