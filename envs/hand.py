"""A kinematic right human forearm and hand in MJCF, its pose parameters and its 21 MediaPipe keypoints.

The hand is a mocap body (the wrist, oriented like the forearm) carrying a forearm and a sleeve, a
palm behind two wrist hinges (flexion, deviation) and five fingers of three segments each (the
thumb: metacarpal, proximal, distal). It has no collision geoms and no mass that matters: it is
posed by writing ``mocap_pos`` / ``mocap_quat`` and the joint angles, then ``mj_kinematics``.

Hand frame (the palm body, right hand): x from the wrist toward the middle finger, z out of the
back of the hand, y toward the thumb. Positive finger flexion curls a finger toward -z (the palm).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from h2r_bench.envs.geometry import quat_from_mat, rot_y, rot_z

PREFIX = "hand_"
HAND_GEOM_GROUP = 5  # rendered only in the human video
FINGERS = ("thumb", "index", "middle", "ring", "pinky")

# name: (base position in the palm frame, yaw of the finger (abduction), segment lengths, radii)
_FINGER_GEOMETRY = {
    "index": ((0.090, 0.027, 0.000), 0.10, (0.042, 0.025, 0.021), (0.0092, 0.0085, 0.0078)),
    "middle": ((0.094, 0.007, 0.000), 0.02, (0.046, 0.028, 0.023), (0.0095, 0.0088, 0.0080)),
    "ring": ((0.089, -0.013, 0.000), -0.08, (0.043, 0.027, 0.022), (0.0090, 0.0083, 0.0076)),
    "pinky": ((0.080, -0.031, 0.000), -0.20, (0.034, 0.020, 0.019), (0.0080, 0.0074, 0.0068)),
    "thumb": ((0.022, 0.026, -0.010), 0.0, (0.046, 0.033, 0.027), (0.0135, 0.0105, 0.0092)),
}
_SEGMENTS = ("prox", "mid", "dist")
# Thumb metacarpal direction in the palm frame: forward-thumbward, rotated so that flexion opposes it.
_THUMB_BASE = rot_z(0.85) @ np.array([[1, 0, 0], [0, np.cos(-1.0), -np.sin(-1.0)], [0, np.sin(-1.0), np.cos(-1.0)]])

# Joint order of the pose vector (18 angles, radians).
JOINT_NAMES = (
    "wrist_flex",
    "wrist_dev",
    "thumb_cmc_abd",
    "thumb_cmc",
    "thumb_mcp",
    "thumb_ip",
    *(f"{f}_{j}" for f in ("index", "middle", "ring", "pinky") for j in ("mcp", "pip", "dip")),
)
# Flexion of each joint at full closure (closure 1.0), per finger.
_FULL_FLEX = {
    "thumb": (0.55, 0.45, 0.75, 1.0),
    "index": (1.45, 1.70, 1.10),
    "middle": (1.50, 1.75, 1.15),
    "ring": (1.50, 1.70, 1.10),
    "pinky": (1.50, 1.60, 1.05),
}
RELAXED = 0.12  # closure of a relaxed open hand

# MediaPipe hand landmark order: the 21 sites the keypoints are read from.
KEYPOINT_NAMES = (
    "wrist",
    "thumb_cmc", "thumb_mcp", "thumb_ip", "thumb_tip",
    "index_mcp", "index_pip", "index_dip", "index_tip",
    "middle_mcp", "middle_pip", "middle_dip", "middle_tip",
    "ring_mcp", "ring_pip", "ring_dip", "ring_tip",
    "pinky_mcp", "pinky_pip", "pinky_dip", "pinky_tip",
)  # fmt: skip
FINGERTIPS = (4, 8, 12, 16, 20)

SKIN_TONES = (  # linear-ish RGB in [0, 1], light to dark
    (0.96, 0.80, 0.69),
    (0.92, 0.74, 0.62),
    (0.87, 0.67, 0.53),
    (0.78, 0.58, 0.44),
    (0.67, 0.47, 0.34),
    (0.55, 0.38, 0.27),
    (0.43, 0.29, 0.20),
    (0.33, 0.22, 0.15),
)
SLEEVE_COLORS = ((0.15, 0.22, 0.45), (0.55, 0.1, 0.12), (0.2, 0.2, 0.22), (0.85, 0.85, 0.82), (0.25, 0.4, 0.25))


def _quat_attr(mat: np.ndarray) -> str:
    return " ".join(f"{v:.6f}" for v in quat_from_mat(mat))


def _site(name: str, pos) -> str:
    p = " ".join(f"{v:.4f}" for v in pos)
    return f'<site name="{PREFIX}kp_{name}" pos="{p}" size="0.004" group="5" rgba="1 0 0 0"/>'


def _geom(name: str, kind: str, material: str, **attrs) -> str:
    extra = " ".join(f'{k}="{v}"' for k, v in attrs.items())
    return (
        f'<geom name="{PREFIX}{name}" type="{kind}" material="{PREFIX}{material}" contype="0" conaffinity="0" '
        f'group="{HAND_GEOM_GROUP}" mass="0.001" {extra}/>'
    )


def _finger_xml(finger: str) -> str:
    base, yaw, lengths, radii = _FINGER_GEOMETRY[finger]
    if finger == "thumb":
        base_mat = _THUMB_BASE
        joints = (
            f'<joint name="{PREFIX}thumb_cmc_abd" axis="0 0 -1" range="-0.3 1.0" limited="true"/>'
            f'<joint name="{PREFIX}thumb_cmc" axis="0 1 0" range="-0.3 1.0" limited="true"/>'
        )
        joint_names = ("mcp", "ip")
        kp_names = ("thumb_cmc", "thumb_mcp", "thumb_ip", "thumb_tip")
    else:
        base_mat = rot_z(yaw)
        joints = f'<joint name="{PREFIX}{finger}_mcp" axis="0 1 0" range="-0.3 1.7" limited="true"/>'
        joint_names = ("pip", "dip")
        kp_names = tuple(f"{finger}_{k}" for k in ("mcp", "pip", "dip", "tip"))
    pos = " ".join(f"{v:.4f}" for v in base)
    xml = f'<body name="{PREFIX}{finger}_prox" pos="{pos}" quat="{_quat_attr(base_mat)}">{joints}'
    closing = "</body>"
    for k, (length, radius) in enumerate(zip(lengths, radii, strict=True)):
        if k > 0:
            xml += (
                f'<body name="{PREFIX}{finger}_{_SEGMENTS[k]}" pos="{lengths[k - 1]:.4f} 0 0">'
                f'<joint name="{PREFIX}{finger}_{joint_names[k - 1]}" axis="0 1 0" range="-0.2 1.9" limited="true"/>'
            )
            closing += "</body>"
        xml += _site(kp_names[k], (0, 0, 0))
        xml += _geom(f"{finger}_{_SEGMENTS[k]}", "capsule", "skin", fromto=f"0 0 0 {length:.4f} 0 0", size=f"{radius:.4f}")
    xml += _site(kp_names[3], (lengths[2] + 0.5 * radii[2], 0, 0))
    return xml + closing


def hand_asset_xml() -> str:
    """Materials of the hand (their rgba is set per clip: skin tone, sleeve colour)."""
    return (
        f'<material name="{PREFIX}skin" rgba="0.87 0.67 0.53 1" specular="0.15" shininess="0.2"/>'
        f'<material name="{PREFIX}sleeve" rgba="0.15 0.22 0.45 1" specular="0.05" shininess="0.05"/>'
    )


def hand_body_xml() -> str:
    """The hand's body tree, to be placed in ``<worldbody>``."""
    palm = "".join(
        [
            _geom("palm", "box", "skin", pos="0.052 0.0 0.0", size="0.040 0.037 0.0115"),
            _geom("knuckles", "capsule", "skin", fromto="0.088 -0.034 0.0 0.090 0.031 0.0", size="0.0125"),
            _geom("palm_edge", "capsule", "skin", fromto="0.012 -0.030 0.0 0.085 -0.036 0.0", size="0.0115"),
            _geom("heel", "capsule", "skin", fromto="0.012 -0.026 0.0 0.012 0.026 0.0", size="0.0125"),
            _geom("thenar", "ellipsoid", "skin", pos="0.034 0.024 -0.007", size="0.030 0.017 0.012"),
        ]
    )
    fingers = "".join(_finger_xml(f) for f in FINGERS)
    forearm = "".join(
        [
            _geom("wrist", "ellipsoid", "skin", pos="-0.004 0 0", size="0.020 0.030 0.016"),
            _geom("forearm", "capsule", "skin", fromto="-0.23 0 0 -0.01 0 0", size="0.022"),
            _geom("forearm_thick", "ellipsoid", "skin", pos="-0.17 0 0", size="0.11 0.034 0.028"),
            _geom("sleeve", "capsule", "sleeve", fromto="-0.75 0 0 -0.24 0 0", size="0.043"),
        ]
    )
    return (
        f'<body name="{PREFIX}root" mocap="true" pos="0 0 -5">{forearm}{_site("wrist", (0, 0, 0))}'
        f'<body name="{PREFIX}palm" gravcomp="1">'
        f'<joint name="{PREFIX}wrist_flex" axis="0 1 0" range="-1.3 1.3" limited="true"/>'
        f'<joint name="{PREFIX}wrist_dev" axis="0 0 1" range="-0.6 0.6" limited="true"/>'
        f"{palm}{fingers}</body></body>"
    )


def finger_angles(closure) -> np.ndarray:
    """The 16 finger joint angles (JOINT_NAMES[2:]) for a closure in [0, 1] per finger (5,) or scalar."""
    closure = np.broadcast_to(np.asarray(closure, dtype=np.float64), (5,))
    parts = [closure[i] * np.asarray(_FULL_FLEX[f]) for i, f in enumerate(FINGERS)]
    return np.concatenate(parts)


@dataclass
class HandPose:
    """One frame of the hand: wrist position, palm orientation (3x3), wrist angles, closure per finger."""

    wrist_pos: np.ndarray
    palm_mat: np.ndarray
    wrist_flex: float = 0.0
    wrist_dev: float = 0.0
    closure: np.ndarray | float = RELAXED

    def forearm_mat(self) -> np.ndarray:
        """Orientation of the forearm (the mocap body): the palm's with the wrist joints undone."""
        return self.palm_mat @ (rot_y(self.wrist_flex) @ rot_z(self.wrist_dev)).T

    def joints(self) -> np.ndarray:
        return np.concatenate([[self.wrist_flex, self.wrist_dev], finger_angles(self.closure)])


class HandRig:
    """Indices of the hand inside a compiled model, and the functions that pose and read it."""

    def __init__(self, model):
        import mujoco

        def jid(name):
            return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, PREFIX + name)

        root = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, PREFIX + "root")
        self.mocap_id = int(model.body_mocapid[root])
        self.qpos_adr = np.array([model.jnt_qposadr[jid(n)] for n in JOINT_NAMES])
        self.site_ids = np.array(
            [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, f"{PREFIX}kp_{n}") for n in KEYPOINT_NAMES]
        )
        names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or "" for g in range(model.ngeom)]
        self.geom_ids = np.array([g for g, n in enumerate(names) if n.startswith(PREFIX)])
        palm = ("palm", "knuckles", "palm_edge", "heel", "thenar")
        self.palm_geoms = np.array([g for g, n in enumerate(names) if n.removeprefix(PREFIX) in palm])
        self.finger_geoms = {f: np.array([g for g, n in enumerate(names) if n.startswith(f"{PREFIX}{f}_")]) for f in FINGERS}
        self.skin_mat = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_MATERIAL, PREFIX + "skin")
        self.sleeve_mat = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_MATERIAL, PREFIX + "sleeve")

    def set_colors(self, model, skin, sleeve) -> None:
        model.mat_rgba[self.skin_mat, :3] = skin
        model.mat_rgba[self.sleeve_mat, :3] = sleeve

    def apply(self, data, pose: HandPose) -> None:
        """Write ``pose`` into ``data`` (call ``mj_kinematics`` afterwards)."""
        data.mocap_pos[self.mocap_id] = pose.wrist_pos
        data.mocap_quat[self.mocap_id] = quat_from_mat(pose.forearm_mat())
        data.qpos[self.qpos_adr] = pose.joints()

    def park(self, data) -> None:
        data.mocap_pos[self.mocap_id] = (0.0, 0.0, -5.0)

    def keypoints(self, data) -> np.ndarray:
        """(21, 3) world positions in MediaPipe order (after ``mj_kinematics``)."""
        return data.site_xpos[self.site_ids].copy()
