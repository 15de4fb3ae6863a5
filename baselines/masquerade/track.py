"""Stage 5, track: drive the sim world's Panda (robosuite's model) to the retargeted grip-site targets.

The controller is the sim dataset's own (``envs.robot.PandaRig``): damped least-squares IK to joint
targets every ``IK_EVERY`` physics steps, computed-torque tracking at 480 Hz, targets interpolated
linearly between protocol frames. Contacts are switched off while tracking (the arm is rendered
alone over the video, nothing in the world should stop it) and switched back on afterwards.
Per frame it records the joints, the finger opening, the grip-site error to the target and whether
the target lies beyond the Panda's reach from its shoulder.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from h2r_bench.envs.robot import IK_EVERY, PandaRig
from h2r_bench.envs.scene import World
from h2r_bench.protocol import PROTOCOL

PANDA_REACH = 0.855  # m, from the shoulder (joint 2) to the grip site, fully stretched
TRACKING_TOLERANCE = 0.05  # m: a frame farther than this from its target is a tracking failure


@dataclass
class ArmRun:
    joints: np.ndarray  # (T, 7)
    opening: np.ndarray  # (T,) finger distance (m)
    eef_pos: np.ndarray  # (T, 3)
    error: np.ndarray  # (T,) grip-site distance to the target (m)
    out_of_reach: np.ndarray  # (T,) bool


def track(world: World, targets, physics: bool = True, steps_per_frame: int | None = None) -> ArmRun:
    """Follow ``targets`` (a ``retarget.GripperTargets``) with the world's Panda at its current base pose."""
    mj, m, d = world.mj, world.model, world.data
    rig: PandaRig = world.panda
    steps = steps_per_frame or round(1.0 / (PROTOCOL.fps * m.opt.timestep))
    num = len(targets.pos)
    saved_flags = int(m.opt.disableflags)
    m.opt.disableflags = saved_flags | int(mj.mjtDisableBit.mjDSBL_CONTACT)
    try:
        mj.mj_resetData(m, d)
        world.hand.park(d)
        rig.reset(d)
        mj.mj_forward(m, d)
        shoulder = d.xpos[world.body_id("robot0_link2")].copy()
        q = rig.ik(d.qpos[rig.qpos].copy(), targets.pos[0], targets.mat[0], iterations=40)
        rig.reset(d, q, targets.opening[0] / 2)
        mj.mj_forward(m, d)
        joints, opening, eef = np.zeros((num, 7)), np.zeros(num), np.zeros((num, 3))
        if physics:
            _simulate(world, rig, targets, steps, q, joints, opening, eef)
        else:
            for k in range(num):
                q = rig.ik(q, targets.pos[k], targets.mat[k], iterations=12)
                d.qpos[rig.qpos] = q
                mj.mj_kinematics(m, d)
                joints[k], opening[k], eef[k] = q, targets.opening[k], rig.eef(d)[0]
    finally:
        m.opt.disableflags = saved_flags
    error = np.linalg.norm(eef - targets.pos, axis=1)
    reach = np.linalg.norm(targets.pos - shoulder, axis=1) > PANDA_REACH
    return ArmRun(joints, opening, eef, error, reach)


def _simulate(world, rig, targets, steps, q_des, joints, opening, eef) -> None:
    mj, m, d = world.mj, world.model, world.data
    dt = m.opt.timestep
    num = len(targets.pos)
    qd_des = np.zeros(7)
    total = (num - 1) * steps
    for step in range(total + 1):
        frame, frac = divmod(step, steps)
        if step % IK_EVERY == 0:
            k1 = min(frame + 1, num - 1)
            u = frac / steps
            pos = (1 - u) * targets.pos[frame] + u * targets.pos[k1]
            mat = targets.mat[frame] if u < 0.5 else targets.mat[k1]
            q_new = rig.ik(q_des, pos, mat)
            qd_des = (q_new - q_des) / (IK_EVERY * dt) if step else np.zeros(7)
            q_des = q_new
            half = 0.5 * targets.opening[frame]
            d.ctrl[rig.finger_act] = (half, -half)
        if frac == 0:
            joints[frame] = d.qpos[rig.qpos]
            opening[frame] = d.qpos[rig.finger_qpos[0]] - d.qpos[rig.finger_qpos[1]]
            eef[frame] = rig.eef(d)[0]
        if step == total:
            break
        d.ctrl[rig.arm_act] = rig.torque(d, q_des, qd_des)
        mj.mj_step(m, d)
