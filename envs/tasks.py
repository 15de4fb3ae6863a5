"""The four sim tasks: where their objects start, the robot's plan, the hand's grasp, the success test.

Every task shares one clock (5 s = 41 frames at 8 FPS) and names its phases so that the human and
the robot do the same thing at the same time: ``contact`` (the embodiment takes hold of / touches
the object), ``grasped`` (fingers closed), ``release`` (lets go), ``retreat`` (gone back). The robot
uses its own grasp (a top-down parallel-jaw grasp, or a closed-gripper push); the hand uses a human
grasp (see :class:`HandGrasp`); only the object motion is shared.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from h2r_bench.envs.catalog import Layout
from h2r_bench.envs.robot import Keyframe, yaw_of
from h2r_bench.envs.scene import (
    BOX_HALF,
    COUNTER_HALF,
    COUNTER_TOP,
    CUBE_HALF,
    CUP_HALF_HEIGHT,
    OBJECT_REST_Z,
    OBJECTS,
    PLATE_HALF_HEIGHT,
    PLATE_RADIUS,
)

CLIP_SECONDS = 5.0
# Footprint radius of each object (m), for placement without overlaps.
FOOTPRINT = {"cube": 0.033, "cup": 0.058, "plate": PLATE_RADIUS, "box": 0.087}


@dataclass(frozen=True)
class HandGrasp:
    """How the hand holds the object, in the approach frame (x: from the person toward the object, z up).

    ``fingers`` / ``dorsal``: directions of the palm's x axis (toward the fingers) and of the back of
    the hand. ``offset``: the object's centre in the palm frame at contact. ``snap``: direction (approach
    frame) along which the hand is slid until it touches the object, or None. ``preclose``: finger
    closure while reaching; ``close``: search each finger's closure up to this until it touches.
    ``toward``: approach frame x is the person-to-object direction ("person") or world +x ("forward").
    """

    fingers: tuple[float, float, float]
    dorsal: tuple[float, float, float]
    offset: tuple[float, float, float]
    snap: tuple[float, float, float] | None
    preclose: float
    close: float | None
    toward: str = "person"
    snap_with: str = "hand"  # "palm": only the palm touches when sliding in (the fingers close afterwards)
    snap_gap: float = 0.001
    lift_after: float = 0.06  # how far the hand backs off (m) when it lets go


@dataclass(frozen=True)
class Phases:
    start: float = 0.3
    contact: float = 1.8
    grasped: float = 2.1
    release: float = 3.9
    retreat: float = 4.7


@dataclass(frozen=True)
class Task:
    """One task: its text, the object it moves, and the functions that script it."""

    name: str
    text: str
    obj: str
    phases: Phases
    grasp: HandGrasp
    place: Callable[[np.random.Generator, Layout], dict[str, tuple[float, float, float]]]
    plan: Callable[[dict[str, np.ndarray], np.ndarray], list[Keyframe]]
    success: Callable[[dict[str, np.ndarray], dict[str, np.ndarray]], bool]
    progress: Callable[[dict[str, np.ndarray], dict[str, np.ndarray]], float]

    def graded(self, start: dict[str, np.ndarray], end: dict[str, np.ndarray]) -> float:
        """Task progress on [0, 100]: exactly 100 when the success test passes, else the continuous form of the test
        (``progress``) kept below 100, so that progress and success never disagree."""
        if self.success(start, end):
            return 100.0
        return 100.0 * min(float(np.clip(self.progress(start, end), 0.0, 1.0)), PARTIAL_CAP)


# The most a rollout that fails its success test can score on progress (so 100 means success, and only success).
PARTIAL_CAP = 0.99


# Objects settle on the counter by up to a fraction of a millimetre when the simulation starts: travel below this
# is no travel, so a robot that touches nothing scores exactly 0.
SETTLE = 0.002


def _share(value: float, required: float) -> float:
    """How much of ``required`` a signed travel ``value`` (m) covers, on [0, 1], counted from ``SETTLE``."""
    return float(np.clip((value - SETTLE) / (required - SETTLE), 0.0, 1.0))


def _xy(rng: np.random.Generator, base: tuple[float, float], layout: Layout, jitter: float) -> tuple[float, float]:
    x = base[0] + layout.offset[0] + rng.uniform(-jitter, jitter)
    y = base[1] * layout.mirror + layout.offset[1] + rng.uniform(-jitter, jitter)
    return x, y


def _placer(task_bases: dict[str, tuple[float, float]], yaw_for: dict[str, tuple[float, float]], min_gap: dict, sweep=None):
    """Placement: the task's objects near their bases, the others on the layout's slots, no overlaps.

    ``sweep`` = (object, dx): that object will slide dx along world x; its path is kept clear.
    """

    def place(rng: np.random.Generator, layout: Layout) -> dict[str, tuple[float, float, float]]:
        for _ in range(200):
            out: dict[str, tuple[float, float, float]] = {}
            for name, base in task_bases.items():
                lo, hi = yaw_for.get(name, (-np.pi, np.pi))
                out[name] = (*_xy(rng, base, layout, 0.03), rng.uniform(lo, hi))
            others = [n for n in OBJECTS if n not in out]
            slots = rng.permutation(len(layout.slots))
            for name, slot in zip(others, slots, strict=False):
                sx, sy = layout.slots[slot]
                out[name] = (sx + rng.uniform(-0.02, 0.02), sy + rng.uniform(-0.02, 0.02), rng.uniform(-np.pi, np.pi))
            if _fits(out, min_gap, sweep):
                return out
        raise RuntimeError(f"no placement found for layout {layout.id}")

    return place


def _fits(out: dict[str, tuple[float, float, float]], min_gap: dict, sweep=None) -> bool:
    names = list(out)
    for name in names:
        x, y, _ = out[name]
        r = FOOTPRINT[name]
        if abs(x) > COUNTER_HALF[0] - r - 0.02 or abs(y) > COUNTER_HALF[1] - r - 0.02:
            return False
    for i, a in enumerate(names):
        for b in names[i + 1 :]:
            gap = min_gap.get(frozenset((a, b)), 0.04)
            if np.hypot(out[a][0] - out[b][0], out[a][1] - out[b][1]) < FOOTPRINT[a] + FOOTPRINT[b] + gap:
                return False
    if sweep is not None:
        moving, dx = sweep
        x0, y0, _ = out[moving]
        for b in names:
            if b == moving:
                continue
            xb, yb, _ = out[b]
            t = np.clip((xb - x0) / dx, 0.0, 1.0)
            if np.hypot(xb - (x0 + t * dx), yb - y0) < FOOTPRINT[moving] + FOOTPRINT[b] + 0.05:
                return False
    return True


def initial_poses(task: Task, rng: np.random.Generator, layout: Layout) -> dict[str, np.ndarray]:
    """(7,) start pose of every object: position on the counter, yaw about z."""
    poses = {}
    for name, (x, y, yaw) in task.place(rng, layout).items():
        poses[name] = np.array([x, y, COUNTER_TOP + OBJECT_REST_Z[name], np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])
    return poses


def _wrap_half_turn(angle: float, period: float) -> float:
    """``angle`` moved by multiples of ``period`` into [-period/2, period/2)."""
    return float((angle + period / 2) % period - period / 2)


# --- pick and place -------------------------------------------------------------------------------


def _plan_pick_place(poses: dict[str, np.ndarray], home: np.ndarray) -> list[Keyframe]:
    cube, plate = poses["cube"][:3], poses["plate"][:3]
    yaw = _wrap_half_turn(yaw_of(poses["cube"][3:]), np.pi / 2)
    place_z = COUNTER_TOP + 2 * PLATE_HALF_HEIGHT + CUBE_HALF + 0.006
    above, grip = cube + (0, 0, 0.10), cube + (0, 0, 0.002)
    over = np.array([plate[0], plate[1], place_z + 0.10])
    put = np.array([plate[0], plate[1], place_z])
    return [
        Keyframe(0.0, tuple(home), 0.0, False),
        Keyframe(0.3, tuple(home), 0.0, False),
        Keyframe(1.3, tuple(above), yaw, False),
        Keyframe(1.8, tuple(grip), yaw, False),
        Keyframe(2.1, tuple(grip), yaw, True),
        Keyframe(2.6, tuple(grip + (0, 0, 0.12)), yaw, True),
        Keyframe(3.4, tuple(over), yaw, True),
        Keyframe(3.9, tuple(put), yaw, True),
        Keyframe(4.15, tuple(put), yaw, False),
        Keyframe(4.7, tuple(put + (0, 0, 0.13)), yaw, False),
        Keyframe(5.0, tuple(put + (0, 0, 0.13)), yaw, False),
    ]


ON_PLATE = PLATE_RADIUS - 0.03  # the cube's centre this close (horizontally) to the plate's: on it


def _on_plate_and_resting(end: dict[str, np.ndarray]) -> tuple[float, bool]:
    cube, plate = end["cube"], end["plate"]
    resting = abs(cube[2] - (plate[2] + PLATE_HALF_HEIGHT + CUBE_HALF)) < 0.01
    return float(np.hypot(*(cube[:2] - plate[:2]))), bool(resting)


def _success_pick_place(start: dict[str, np.ndarray], end: dict[str, np.ndarray]) -> bool:
    distance, resting = _on_plate_and_resting(end)
    return bool(distance < ON_PLATE and resting and _others_still(start, end, ("cube", "plate")))


def _progress_pick_place(start: dict[str, np.ndarray], end: dict[str, np.ndarray]) -> float:
    """The share of the way from the cube's start to within ``ON_PLATE`` of the plate's centre (horizontally), halved
    unless the cube rests on the plate's surface height; 0 when another object was knocked."""
    if not _others_still(start, end, ("cube", "plate")):
        return 0.0
    before = float(np.hypot(*(start["cube"][:2] - start["plate"][:2])))
    distance, resting = _on_plate_and_resting(end)
    approach = _share(before - distance, before - ON_PLATE)
    return approach * (1.0 if resting else 0.5)


# --- grab cup -------------------------------------------------------------------------------------


def _plan_grab_cup(poses: dict[str, np.ndarray], home: np.ndarray) -> list[Keyframe]:
    cup = poses["cup"][:3]
    yaw = _wrap_half_turn(yaw_of(poses["cup"][3:]), np.pi)  # jaws close across the handle's direction
    grip = cup + (0, 0, CUP_HALF_HEIGHT - 0.022)
    lifted = grip + (-0.04, 0, 0.13)
    return [
        Keyframe(0.0, tuple(home), 0.0, False),
        Keyframe(0.3, tuple(home), 0.0, False),
        Keyframe(1.3, tuple(grip + (0, 0, 0.10)), yaw, False),
        Keyframe(1.8, tuple(grip), yaw, False),
        Keyframe(2.1, tuple(grip), yaw, True),
        Keyframe(3.2, tuple(lifted), yaw, True),
        Keyframe(5.0, tuple(lifted + (-0.02, 0, 0.01)), yaw, True),
    ]


CUP_LIFT = 0.08
CUP_TILT = np.deg2rad(20)


def _success_grab_cup(start: dict[str, np.ndarray], end: dict[str, np.ndarray]) -> bool:
    lifted = end["cup"][2] - start["cup"][2] > CUP_LIFT
    upright = _tilt(end["cup"]) < CUP_TILT
    return bool(lifted and upright and _others_still(start, end, ("cup",)))


def _progress_grab_cup(start: dict[str, np.ndarray], end: dict[str, np.ndarray]) -> float:
    """The cup's lift as a share of the required 8 cm; 0 when it tipped over or another object was knocked."""
    if _tilt(end["cup"]) >= CUP_TILT or not _others_still(start, end, ("cup",)):
        return 0.0
    return _share(end["cup"][2] - start["cup"][2], CUP_LIFT)


# --- push box -------------------------------------------------------------------------------------

PUSH = 0.14


def _plan_push_box(poses: dict[str, np.ndarray], home: np.ndarray) -> list[Keyframe]:
    box = poses["box"][:3]
    yaw = 0.0
    z = COUNTER_TOP + 0.035
    behind = np.array([box[0] - BOX_HALF[0] - 0.035, box[1], z])
    pushed = behind + (PUSH + 0.03, 0, 0)
    return [
        Keyframe(0.0, tuple(home), 0.0, True),
        Keyframe(0.3, tuple(home), 0.0, True),
        Keyframe(1.3, tuple(behind + (0, 0, 0.10)), yaw, True),
        Keyframe(1.8, tuple(behind), yaw, True),
        Keyframe(3.6, tuple(pushed), yaw, True),
        Keyframe(3.9, tuple(pushed - (0.03, 0, 0)), yaw, True),
        Keyframe(4.7, tuple(pushed + (-0.05, 0, 0.12)), yaw, True),
        Keyframe(5.0, tuple(pushed + (-0.05, 0, 0.12)), yaw, True),
    ]


SLIDE = 0.09  # push and pull: the travel along world x the success test requires (m)
SLIDE_SIDEWAYS = 0.04  # ... and the most it may drift sideways


def _push_box_sides(start: dict[str, np.ndarray], end: dict[str, np.ndarray]) -> bool:
    """The push test's side conditions: little sideways drift, turn and tilt; nothing else knocked."""
    d = end["box"][:3] - start["box"][:3]
    turned = abs(_wrap_half_turn(yaw_of(end["box"][3:]) - yaw_of(start["box"][3:]), 2 * np.pi))
    return bool(abs(d[1]) < SLIDE_SIDEWAYS and turned < np.deg2rad(25) and _tilt(end["box"]) < 0.1
                and _others_still(start, end, ("box",)))


def _success_push_box(start: dict[str, np.ndarray], end: dict[str, np.ndarray]) -> bool:
    return bool(end["box"][0] - start["box"][0] > SLIDE and _push_box_sides(start, end))


def _progress_push_box(start: dict[str, np.ndarray], end: dict[str, np.ndarray]) -> float:
    """The box's forward travel as a share of the required 9 cm; 0 when a side condition of the test fails."""
    return _share(end["box"][0] - start["box"][0], SLIDE) if _push_box_sides(start, end) else 0.0


# --- pull plate -----------------------------------------------------------------------------------

PULL = 0.14


def _plan_pull_plate(poses: dict[str, np.ndarray], home: np.ndarray) -> list[Keyframe]:
    plate = poses["plate"][:3]
    z = COUNTER_TOP + 0.014
    beyond = np.array([plate[0] + PLATE_RADIUS + 0.03, plate[1], z])
    pulled = beyond - (PULL + 0.008, 0, 0)
    return [
        Keyframe(0.0, tuple(home), 0.0, True),
        Keyframe(0.3, tuple(home), 0.0, True),
        Keyframe(1.3, tuple(beyond + (0, 0, 0.10)), 0.0, True),
        Keyframe(1.8, tuple(beyond), 0.0, True),
        Keyframe(3.6, tuple(pulled), 0.0, True),
        Keyframe(3.9, tuple(pulled + (0.02, 0, 0.01)), 0.0, True),
        Keyframe(4.7, tuple(pulled + (0.02, 0, 0.14)), 0.0, True),
        Keyframe(5.0, tuple(pulled + (0.02, 0, 0.14)), 0.0, True),
    ]


def _pull_plate_sides(start: dict[str, np.ndarray], end: dict[str, np.ndarray]) -> bool:
    """The pull test's side conditions: little sideways drift and tilt; nothing else knocked."""
    return bool(abs(end["plate"][1] - start["plate"][1]) < SLIDE_SIDEWAYS and _tilt(end["plate"]) < 0.1
                and _others_still(start, end, ("plate",)))


def _success_pull_plate(start: dict[str, np.ndarray], end: dict[str, np.ndarray]) -> bool:
    return bool(start["plate"][0] - end["plate"][0] > SLIDE and _pull_plate_sides(start, end))


def _progress_pull_plate(start: dict[str, np.ndarray], end: dict[str, np.ndarray]) -> float:
    """The plate's travel toward the person as a share of the required 9 cm; 0 when a side condition fails."""
    return _share(start["plate"][0] - end["plate"][0], SLIDE) if _pull_plate_sides(start, end) else 0.0


# --- shared ---------------------------------------------------------------------------------------


def _tilt(pose: np.ndarray) -> float:
    """Angle (rad) between an object's z axis and the world's."""
    w, x, y, _ = pose[3:]
    return float(np.arccos(np.clip(1.0 - 2.0 * (x * x + y * y), -1.0, 1.0)))


def _others_still(start: dict[str, np.ndarray], end: dict[str, np.ndarray], moved: tuple[str, ...]) -> bool:
    """Objects the task does not move stayed within 1 cm (the robot did not knock anything)."""
    return all(np.linalg.norm(end[n][:3] - start[n][:3]) < 0.01 for n in start if n not in moved)


_PICK_BASES = {"cube": (-0.10, 0.11), "plate": (0.03, -0.11)}
TASKS: dict[str, Task] = {
    t.name: t
    for t in (
        Task(
            name="pick_place",
            text="pick up the cube and place it on the plate",
            obj="cube",
            phases=Phases(contact=1.8, grasped=2.1, release=3.9, retreat=4.7),
            grasp=HandGrasp(
                fingers=(0.9, 0.0, -0.43), dorsal=(0.0, 0.0, 1.0), offset=(0.105, 0.0, -0.05),
                snap=None, preclose=0.15, close=1.0,
            ),
            place=_placer(_PICK_BASES, {}, {frozenset(("cube", "plate")): 0.08}),
            plan=_plan_pick_place,
            success=_success_pick_place,
            progress=_progress_pick_place,
        ),
        Task(
            name="grab_cup",
            text="grab the cup",
            obj="cup",
            phases=Phases(contact=1.8, grasped=2.1, release=9.0, retreat=9.0),
            grasp=HandGrasp(
                fingers=(0.99, 0.0, -0.1), dorsal=(0.0, -1.0, 0.0), offset=(0.058, -0.02, -0.046),
                snap=(0.0, 1.0, 0.0), preclose=0.1, close=1.0, snap_with="palm", snap_gap=0.004,
            ),
            place=_placer({"cup": (-0.07, 0.05)}, {"cup": (np.pi / 2 - 0.4, np.pi / 2 + 0.4)}, {}),
            plan=_plan_grab_cup,
            success=_success_grab_cup,
            progress=_progress_grab_cup,
        ),
        Task(
            name="push_box",
            text="push the box forward",
            obj="box",
            phases=Phases(contact=1.8, grasped=1.8, release=3.6, retreat=4.7),
            grasp=HandGrasp(
                fingers=(0.5, 0.0, -0.87), dorsal=(-1.0, 0.0, 0.0), offset=(0.045, 0.0, -0.07),
                snap=(1.0, 0.0, 0.0), preclose=0.2, close=None, toward="forward",
            ),
            place=_placer({"box": (-0.14, 0.05)}, {"box": (-0.15, 0.15)}, {}, sweep=("box", PUSH + 0.03)),
            plan=_plan_push_box,
            success=_success_push_box,
            progress=_progress_push_box,
        ),
        Task(
            name="pull_plate",
            text="pull the plate toward you",
            obj="plate",
            phases=Phases(contact=1.8, grasped=1.8, release=3.6, retreat=4.7),
            grasp=HandGrasp(
                fingers=(0.85, 0.0, -0.52), dorsal=(0.0, 0.0, 1.0), offset=(0.02, 0.0, -0.06),
                snap=(0.0, 0.0, -1.0), preclose=0.55, close=None, toward="forward",
            ),
            place=_placer({"plate": (0.0, 0.04)}, {}, {}, sweep=("plate", -PULL - 0.03)),
            plan=_plan_pull_plate,
            success=_success_pull_plate,
            progress=_progress_pull_plate,
        ),
    )
}
TASK_NAMES = tuple(TASKS)
