"""The Panda's scripted controller: damped least-squares IK to joint targets, computed-torque tracking.

A plan is a list of end-effector keyframes (time, grip-site position, yaw, gripper closed?). Between
keyframes the target moves on a minimum-jerk profile; every ``IK_EVERY`` physics steps the target is
turned into joint angles by IK (warm-started, pulled toward a rest posture in the null space), and
every step the arm gets ``M (kp e + kd de) + bias`` clipped to the Panda's torque limits. The gripper
uses robosuite's position actuators. Objects move only through contact physics.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from h2r_bench.envs.geometry import mat_from_quat, quat_from_mat, rot_z, smoothstep

ARM_JOINTS = tuple(f"robot0_joint{i}" for i in range(1, 8))
FINGER_JOINTS = ("gripper0_finger_joint1", "gripper0_finger_joint2")
EEF_SITE = "gripper0_grip_site"
# Rest posture (robosuite's Panda init_qpos): gripper down in front of the base.
REST_QPOS = np.array([0.0, np.pi / 16.0, 0.0, -np.pi / 2.0 - np.pi / 3.0, 0.0, np.pi - 0.2, np.pi / 4.0])
GRIPPER_OPEN, GRIPPER_CLOSED = 0.04, 0.0
IK_EVERY = 6
KP, KD = 900.0, 60.0

# Grip-site orientation with the gripper pointing straight down at yaw 0 (as at the rest posture).
DOWN = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])


@dataclass(frozen=True)
class Keyframe:
    """Grip-site target at time ``t`` (s): position (m), yaw (rad) about world z, gripper closed."""

    t: float
    pos: tuple[float, float, float]
    yaw: float
    closed: bool


def eef_target(plan: list[Keyframe], t: float) -> tuple[np.ndarray, float, bool]:
    """Interpolated (position, yaw, closed) of a plan at time ``t``; the gripper switches at keyframes."""
    if t <= plan[0].t:
        k = plan[0]
        return np.asarray(k.pos, dtype=np.float64), k.yaw, k.closed
    for a, b in zip(plan, plan[1:]):
        if t <= b.t:
            u = float(smoothstep((t - a.t) / max(b.t - a.t, 1e-9)))
            pos = (1 - u) * np.asarray(a.pos) + u * np.asarray(b.pos)
            return pos, (1 - u) * a.yaw + u * b.yaw, b.closed
    k = plan[-1]
    return np.asarray(k.pos, dtype=np.float64), k.yaw, k.closed


class PandaRig:
    """Indices of the Panda inside the world model, IK and the torque law."""

    def __init__(self, model):
        import mujoco

        self.mj = mujoco
        self.model = model
        jid = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in ARM_JOINTS]
        fid = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in FINGER_JOINTS]
        self.qpos = np.array([model.jnt_qposadr[j] for j in jid])
        self.dof = np.array([model.jnt_dofadr[j] for j in jid])
        self.finger_qpos = np.array([model.jnt_qposadr[j] for j in fid])
        self.finger_dof = np.array([model.jnt_dofadr[j] for j in fid])
        self.lower = model.jnt_range[jid, 0].copy()
        self.upper = model.jnt_range[jid, 1].copy()
        self.site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, EEF_SITE)
        act = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, f"robot0_torq_j{i}") for i in range(1, 8)]
        self.arm_act = np.array(act)
        self.torque_limit = model.actuator_ctrlrange[act, 1].copy()
        self.finger_act = np.array(
            [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, f"gripper0_gripper_finger_joint{i}") for i in (1, 2)]
        )
        self.scratch = mujoco.MjData(model)
        self._jacp = np.zeros((3, model.nv))
        self._jacr = np.zeros((3, model.nv))
        self._mass = np.zeros((model.nv, model.nv))

    def reset(self, data, q: np.ndarray = REST_QPOS, opening: float = GRIPPER_OPEN) -> None:
        data.qpos[self.qpos] = q
        data.qvel[self.dof] = 0.0
        data.qpos[self.finger_qpos] = (opening, -opening)
        data.qvel[self.finger_dof] = 0.0

    def eef(self, data) -> tuple[np.ndarray, np.ndarray]:
        """Grip-site position and 3x3 orientation (after kinematics)."""
        return data.site_xpos[self.site].copy(), data.site_xmat[self.site].reshape(3, 3).copy()

    def ik(self, q_start: np.ndarray, pos: np.ndarray, mat: np.ndarray, iterations: int = 4) -> np.ndarray:
        """Joint angles that put the grip site at ``pos`` / ``mat`` (damped least squares, warm start)."""
        mj, m, d = self.mj, self.model, self.scratch
        q = np.array(q_start, dtype=np.float64)
        quat_goal = quat_from_mat(mat)
        err_rot = np.zeros(3)
        quat = np.zeros(4)
        for _ in range(iterations):
            d.qpos[self.qpos] = q
            mj.mj_kinematics(m, d)
            mj.mj_comPos(m, d)
            err_pos = pos - d.site_xpos[self.site]
            mj.mju_mat2Quat(quat, d.site_xmat[self.site])
            mj.mju_subQuat(err_rot, quat_goal, quat)  # in the site's frame
            err_rot = d.site_xmat[self.site].reshape(3, 3) @ err_rot
            mj.mj_jacSite(m, d, self._jacp, self._jacr, self.site)
            jac = np.vstack([self._jacp[:, self.dof], self._jacr[:, self.dof]])
            err = np.concatenate([err_pos, err_rot])
            jjt = jac @ jac.T + 1e-4 * np.eye(6)
            dq = jac.T @ np.linalg.solve(jjt, err)
            null = np.eye(7) - jac.T @ np.linalg.solve(jjt, jac)
            dq += null @ (0.1 * (REST_QPOS - q))
            q = np.clip(q + dq, self.lower, self.upper)
        return q

    def torque(self, data, q_des: np.ndarray, qd_des: np.ndarray) -> np.ndarray:
        mj, m = self.mj, self.model
        mj.mj_fullM(m, self._mass, data.qM)
        mass = self._mass[np.ix_(self.dof, self.dof)]
        err = q_des - data.qpos[self.qpos]
        derr = qd_des - data.qvel[self.dof]
        tau = mass @ (KP * err + KD * derr) + data.qfrc_bias[self.dof]
        return np.clip(tau, -self.torque_limit, self.torque_limit)


@dataclass
class RobotRun:
    """What a physics run records at each protocol frame."""

    qpos: np.ndarray  # (T, nq) full world state (robot, objects; hand untouched)
    joints: np.ndarray  # (T, 7)
    eef_pos: np.ndarray  # (T, 3)
    eef_quat: np.ndarray  # (T, 4) w, x, y, z
    gripper: np.ndarray  # (T,) finger opening (m, distance between the fingers)
    command: np.ndarray  # (T, 7) commanded grip-site position (3), rotation vector (3), gripper closed (1)


def run_plan(world, plan: list[Keyframe], num_frames: int, steps_per_frame: int) -> RobotRun:
    """Simulate the Panda following ``plan`` from the world's current state; record every frame."""
    from h2r_bench.envs.geometry import rotvec_from_mat

    mj, m, d = world.mj, world.model, world.data
    rig: PandaRig = world.panda
    dt = m.opt.timestep
    mj.mj_forward(m, d)
    q_des = rig.ik(d.qpos[rig.qpos].copy(), *_target_pose(plan, 0.0)[:2], iterations=30)
    qd_des = np.zeros(7)
    frames = {k: [] for k in ("qpos", "joints", "eef_pos", "eef_quat", "gripper", "command")}
    total = (num_frames - 1) * steps_per_frame
    for step in range(total + 1):
        t = step * dt
        if step % IK_EVERY == 0:
            pos, mat, closed = _target_pose(plan, t)
            q_new = rig.ik(q_des, pos, mat)
            qd_des = (q_new - q_des) / (IK_EVERY * dt) if step else np.zeros(7)
            q_des = q_new
            opening = GRIPPER_CLOSED if closed else GRIPPER_OPEN
            d.ctrl[rig.finger_act] = (opening, -opening)
        if step % steps_per_frame == 0:
            pos_c, mat_c, closed_c = _target_pose(plan, t)
            eef_pos, eef_mat = rig.eef(d)
            frames["qpos"].append(d.qpos.copy())
            frames["joints"].append(d.qpos[rig.qpos].copy())
            frames["eef_pos"].append(eef_pos)
            frames["eef_quat"].append(quat_from_mat(eef_mat))
            frames["gripper"].append(float(d.qpos[rig.finger_qpos[0]] - d.qpos[rig.finger_qpos[1]]))
            frames["command"].append(np.concatenate([pos_c, rotvec_from_mat(mat_c), [1.0 if closed_c else 0.0]]))
        if step == total:
            break
        d.ctrl[rig.arm_act] = rig.torque(d, q_des, qd_des)
        mj.mj_step(m, d)
    return RobotRun(**{k: np.asarray(v) for k, v in frames.items()})


def _target_pose(plan: list[Keyframe], t: float) -> tuple[np.ndarray, np.ndarray, bool]:
    pos, yaw, closed = eef_target(plan, t)
    return pos, rot_z(yaw) @ DOWN, closed


def yaw_of(quat: np.ndarray) -> float:
    """Yaw (rad, about world z) of a body's orientation quaternion."""
    mat = mat_from_quat(quat)
    return float(np.arctan2(mat[1, 0], mat[0, 0]))
