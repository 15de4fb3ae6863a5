"""The human demonstration: where the hand is at each frame, given the object's trajectory.

The hand reaches from a rest pose to a grasp of its own (``HandGrasp``: placed relative to the
object, slid into contact, each finger closed until it touches the object or the counter), then
moves rigidly with the object between ``contact`` and ``release`` — the object motion comes from
the robot's physics run, so both videos show the object on exactly the same path — then opens and
goes back. The forearm always points back toward the person's shoulder (wrist angles absorb it).
"""

from __future__ import annotations

import numpy as np

from h2r_bench.envs import hand as hand_mod
from h2r_bench.envs.geometry import frame_from_axes, mat_from_quat, pose_matrix, quat_from_mat, slerp, smoothstep
from h2r_bench.envs.hand import HandPose
from h2r_bench.envs.tasks import Task

SHOULDER = np.array([-0.60, -0.62, 1.22])  # the demonstrator's right shoulder (beside the robot)
CONTACT_GAP = 0.001


def approach_frame(obj_pos: np.ndarray, toward: str) -> np.ndarray:
    """3x3 frame: x horizontal from the person to the object (or world +x), z up."""
    if toward == "forward":
        x = np.array([1.0, 0.0, 0.0])
    else:
        x = np.array([obj_pos[0] - SHOULDER[0], obj_pos[1] - SHOULDER[1], 0.0])
    return frame_from_axes(x, np.array([0.0, 0.0, 1.0]))


def aim_forearm(pose: HandPose) -> HandPose:
    """Set the wrist angles so the forearm points from the shoulder to the wrist (within joint range)."""
    direction = pose.wrist_pos - SHOULDER
    v = pose.palm_mat.T @ (direction / np.linalg.norm(direction))
    pose.wrist_flex = float(np.clip(np.arcsin(np.clip(v[2], -1, 1)), -1.2, 1.2))
    pose.wrist_dev = float(np.clip(np.arctan2(-v[1], v[0]), -0.55, 0.55))
    return pose


def _distance(world, geoms_a: np.ndarray, geoms_b: np.ndarray) -> float:
    mj, m, d = world.mj, world.model, world.data
    best = 1.0
    for a in geoms_a:
        for b in geoms_b:
            best = min(best, mj.mj_geomDistance(m, d, int(a), int(b), 0.3, None))
    return best


def _pose_hand(world, pose: HandPose) -> None:
    world.hand.apply(world.data, pose)
    world.mj.mj_kinematics(world.model, world.data)


def grasp_pose(world, task: Task, obj_pose: np.ndarray) -> HandPose:
    """The hand's pose at contact with the object at ``obj_pose`` (world state is modified)."""
    g = task.grasp
    world.set_object_pose(task.obj, obj_pose)
    frame = approach_frame(obj_pose[:3], g.toward)
    palm = frame_from_axes(frame @ np.asarray(g.fingers), frame @ np.asarray(g.dorsal))
    wrist = obj_pose[:3] - palm @ np.asarray(g.offset)
    pose = aim_forearm(HandPose(wrist, palm, closure=np.full(5, g.preclose)))
    targets = world.object_geoms[task.obj]
    palm_geoms = world.hand.palm_geoms
    hand_geoms = np.concatenate([world.hand.finger_geoms[f] for f in hand_mod.FINGERS] + [palm_geoms])
    if g.snap is not None:
        direction = frame @ np.asarray(g.snap)
        touching = palm_geoms if g.snap_with == "palm" else hand_geoms
        for _ in range(5):
            _pose_hand(world, pose)
            gap = _distance(world, touching, targets) - g.snap_gap
            if abs(gap) < 5e-4:
                break
            pose.wrist_pos = pose.wrist_pos + gap * direction
        aim_forearm(pose)
    if g.close is not None:
        pose.closure = _close_fingers(world, pose, np.concatenate([targets, [world.geom_id("counter_top")]]), g.preclose, g.close)
    return pose


def _close_fingers(world, pose: HandPose, blockers: np.ndarray, start: float, stop: float) -> np.ndarray:
    """Per finger, the largest closure reached from ``start`` toward ``stop`` before touching ``blockers``.

    A coarse scan finds the first closure that touches (a bisection alone could jump through a
    small object), then bisection refines it. A finger already touching at ``start`` opens instead.
    """
    closure = np.full(5, start)
    for i, finger in enumerate(hand_mod.FINGERS):
        geoms = world.hand.finger_geoms[finger]

        def free(c, i=i, geoms=geoms):
            closure[i] = c
            pose.closure = closure
            _pose_hand(world, pose)
            return _distance(world, geoms, blockers) > CONTACT_GAP

        lo = start
        if not free(lo):  # open up (down to slight extension) until the finger is clear
            for c in np.arange(start - 0.05, -0.31, -0.05):
                if free(c):
                    lo = c
                    break
            else:
                closure[i] = 0.0
                continue
        hi = None
        for c in np.arange(lo + 0.05, stop + 1e-9, 0.05):
            if not free(c):
                hi = c
                break
            lo = c
        if hi is not None:
            for _ in range(5):
                mid = 0.5 * (lo + hi)
                lo, hi = (mid, hi) if free(mid) else (lo, mid)
        closure[i] = lo
    return closure.copy()


def rest_pose(obj_pos: np.ndarray) -> HandPose:
    """A relaxed hand held between the person and the object, palm down."""
    to_obj = np.array([obj_pos[0] - SHOULDER[0], obj_pos[1] - SHOULDER[1], 0.0])
    to_obj /= np.linalg.norm(to_obj)
    wrist = SHOULDER + 0.45 * to_obj + np.array([0.0, 0.0, -0.27])
    palm = frame_from_axes(to_obj + np.array([0.0, 0.0, -0.35]), np.array([0.0, 0.0, 1.0]))
    return aim_forearm(HandPose(wrist, palm, closure=hand_mod.RELAXED))


def _blend(a: HandPose, b: HandPose, u: float) -> HandPose:
    """Pose between ``a`` and ``b`` (position lerp, orientation slerp, closures lerp)."""
    u = float(u)
    quat = slerp(quat_from_mat(a.palm_mat), quat_from_mat(b.palm_mat), u)
    closure = (1 - u) * np.broadcast_to(a.closure, (5,)) + u * np.broadcast_to(b.closure, (5,))
    return aim_forearm(HandPose((1 - u) * a.wrist_pos + u * b.wrist_pos, mat_from_quat(quat), closure=closure))


def _moved_with(pose: HandPose, obj_from: np.ndarray, obj_to: np.ndarray) -> HandPose:
    """``pose`` carried rigidly by the object's motion from pose ``obj_from`` to ``obj_to`` (7,)."""
    t_from = pose_matrix(obj_from[:3], mat_from_quat(obj_from[3:]))
    t_to = pose_matrix(obj_to[:3], mat_from_quat(obj_to[3:]))
    moved = t_to @ np.linalg.inv(t_from) @ pose_matrix(pose.wrist_pos, pose.palm_mat)
    return aim_forearm(HandPose(moved[:3, 3], moved[:3, :3], closure=pose.closure))


def hand_trajectory(world, task: Task, obj_traj: np.ndarray, times: np.ndarray) -> list[HandPose]:
    """Per-frame hand poses for a task whose object follows ``obj_traj`` (T, 7) at ``times`` (T,)."""
    ph, g = task.phases, task.grasp
    k_contact = int(np.searchsorted(times, ph.contact - 1e-9))
    k_release = min(int(np.searchsorted(times, ph.release - 1e-9)), len(times) - 1)
    contact_obj = obj_traj[min(k_contact, len(times) - 1)]
    grasp = grasp_pose(world, task, contact_obj)
    rest = rest_pose(obj_traj[0][:3])
    frame = approach_frame(contact_obj[:3], g.toward)
    back = -(frame @ np.asarray(g.snap)) if g.snap is not None else np.zeros(3)
    pre = HandPose(grasp.wrist_pos + 0.05 * back + np.array([0, 0, 0.06]), grasp.palm_mat, closure=np.full(5, g.preclose))
    open_grasp = HandPose(grasp.wrist_pos, grasp.palm_mat, closure=np.full(5, g.preclose))
    release_obj = obj_traj[k_release]
    released = _moved_with(open_grasp, contact_obj, release_obj)
    backed = HandPose(
        released.wrist_pos + g.lift_after * back + np.array([0, 0, g.lift_after]), released.palm_mat, closure=hand_mod.RELAXED
    )
    poses = []
    for k, t in enumerate(times):
        if t < ph.start:
            pose = aim_forearm(HandPose(rest.wrist_pos.copy(), rest.palm_mat, closure=hand_mod.RELAXED))
        elif t < ph.contact - 0.4:
            pose = _blend(rest, pre, smoothstep((t - ph.start) / (ph.contact - 0.4 - ph.start)))
        elif t < ph.contact:
            pose = _blend(pre, open_grasp, smoothstep((t - ph.contact + 0.4) / 0.4))
        elif t < ph.release:
            u = smoothstep((t - ph.contact) / max(ph.grasped - ph.contact, 1e-6)) if ph.grasped > ph.contact else 1.0
            held = _blend(open_grasp, grasp, u)
            pose = _moved_with(held, contact_obj, obj_traj[k])
        elif t < ph.release + 0.35:
            closed = _moved_with(grasp, contact_obj, release_obj)
            pose = _blend(closed, backed, smoothstep((t - ph.release) / 0.35))
        else:
            pose = _blend(backed, rest, smoothstep((t - ph.release - 0.35) / max(ph.retreat - ph.release - 0.35, 1e-6)))
        poses.append(pose)
    return poses
