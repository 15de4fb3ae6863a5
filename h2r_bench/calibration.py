"""Camera calibration of a clip: pinhole intrinsics, optional per-frame extrinsics, optional robot base poses.

A model may use it (``ModelInput.calibration``): it is how the scene was filmed, not a label of what
happens in it. Sim splits publish it from their recipe (``meta["camera_fovy"]`` and the
``camera_poses`` extra); other splits carry it in ``meta["calibration"]``, written from a
``cam.json`` given to ``h2r-bench data convert folders --camera`` or ``h2r-bench synth --camera``, or
from EPIC-Fields by ``h2r-bench data convert epic --fields`` (``h2r_bench/convert/epic_fields.py``).

``cam.json`` (every length in metres, pixels with x right, y down, pixel centres at +0.5)::

    {
      "format": "h2r-bench.camera", "version": 1,
      "width": 456, "height": 256,              # the image the intrinsics refer to (the source video)
      "fx": 230.0, "fy": 230.0, "cx": 228.0, "cy": 128.0,    # or "fovy_deg": 58.0 (square pixels, centred)
      "distortion": [k1, k2, p1, p2],           # optional, OpenCV order; recorded, not undistorted
      "camera_to_world": [[4x4], ...],          # optional: one 4x4 for a still camera or one per
                                                #   protocol frame; OpenCV camera axes (x right,
                                                #   y down, z forward); world z points up
      "robot_bases": {"right": [x, y, z, qw, qx, qy, qz], "left": [...]}   # optional, world frame
    }

Without ``camera_to_world`` the camera is still at the documented default pose (``DEFAULT_EYE``,
looking along world +x tilted down by ``DEFAULT_PITCH_DEG``); without ``robot_bases`` the arms
stand at the "shoulders" (``DEFAULT_SHOULDERS``, beside and below the camera). Both defaults are
recorded as such (``defaults``). Intrinsics are brought to the protocol frame (resize to cover
416 x 224, centre crop) by :meth:`Calibration.to_protocol`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from h2r_bench.errors import DatasetError, SourceError
from h2r_bench.protocol import PROTOCOL, ClipSpec

FORMAT = "h2r-bench.camera"
VERSION = 1
DEFAULT_EYE = (0.0, 0.0, 1.45)
DEFAULT_PITCH_DEG = 45.0
DEFAULT_FOVY_DEG = 58.0  # EPIC's GoPro frames cropped to 456 x 256, when no EPIC-Fields camera is given
DEFAULT_SHOULDERS = {"right": (0.05, -0.20, 1.15, 1.0, 0.0, 0.0, 0.0), "left": (0.05, 0.20, 1.15, 1.0, 0.0, 0.0, 0.0)}
# The Panda's base in every sim clip (world frame, metres): on the counter top, the -x side of the sim world
# (h2r_bench.envs.scene.ROBOT_BASE is this constant). Sim clips do not store it; their calibration publishes it.
SIM_ROBOT_BASE = (-0.56, 0.0, 0.80)
# MuJoCo camera axes (x right, y up, looking along -z) <-> OpenCV (x right, y down, looking along +z)
MJ_FROM_CV = np.diag([1.0, -1.0, -1.0])


# ---- the stored camera row ---------------------------------------------------------------------------------
# A sim clip stores its camera per frame as one row of 12 values (the ``camera_poses`` extra, (T, 12)): the MuJoCo
# camera's position (x, y, z, world frame, metres), then its orientation as the row-major 3x3 matrix whose columns
# are the camera's x (right), y (up) and z (backward: it looks along -z) axes. This pair is its one codec.
CAMERA_ROW_SIZE = 12


def camera_from_row(row: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A camera row (12,) or rows (T, 12) -> (pos (..., 3), mat (..., 3, 3)) of the MuJoCo camera, float64."""
    row = np.asarray(row, dtype=np.float64)
    if row.ndim == 0 or row.shape[-1] != CAMERA_ROW_SIZE:
        raise DatasetError(f"camera row: expected {CAMERA_ROW_SIZE} values per frame (position x, y, z, then the "
                           f"row-major 3x3 MuJoCo camera frame), got shape {row.shape}; rebuild the split's "
                           "camera_poses extra with `h2r-bench data build-sim`")
    return row[..., :3], row[..., 3:].reshape(*row.shape[:-1], 3, 3)


def camera_to_row(pos: np.ndarray, mat: np.ndarray) -> np.ndarray:
    """(pos (..., 3), mat (..., 3, 3)) of a MuJoCo camera -> its row(s) (..., 12); the inverse of `camera_from_row`."""
    pos, mat = np.asarray(pos), np.asarray(mat)
    if pos.shape[-1:] != (3,) or mat.shape[-2:] != (3, 3) or pos.shape[:-1] != mat.shape[:-2]:
        raise DatasetError(f"camera row: expected pos (..., 3) and mat (..., 3, 3) of one shape, got {pos.shape} "
                           f"and {mat.shape}")
    return np.concatenate([pos, mat.reshape(*mat.shape[:-2], 9)], axis=-1)


def default_camera_to_world() -> np.ndarray:
    """4x4 OpenCV camera-to-world of the default still camera (looking along +x, pitched down)."""
    pitch = math.radians(DEFAULT_PITCH_DEG)
    forward = np.array([math.cos(pitch), 0.0, -math.sin(pitch)])
    right = np.array([0.0, -1.0, 0.0])
    down = np.cross(forward, right)
    pose = np.eye(4)
    pose[:3, :3] = np.stack([right, down, forward], axis=1)
    pose[:3, 3] = DEFAULT_EYE
    return pose


@dataclass
class Calibration:
    """Intrinsics at (width, height); ``camera_to_world`` (T, 4, 4) OpenCV axes or None; robot bases (7,) wxyz."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    camera_to_world: np.ndarray | None = None
    robot_bases: dict[str, np.ndarray] = field(default_factory=dict)
    distortion: list[float] | None = None
    defaults: list[str] = field(default_factory=list)  # which parts are documented defaults, not measured
    source: str = "cam.json"

    # ---- conversions -------------------------------------------------------------------------------------
    @property
    def fovy_deg(self) -> float:
        return math.degrees(2.0 * math.atan(0.5 * self.height / self.fy))

    def matrix(self) -> np.ndarray:
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def poses(self, num_frames: int) -> np.ndarray:
        """(T, 4, 4) camera-to-world (OpenCV axes) for every frame; the default pose where none is known."""
        if self.camera_to_world is None:
            return np.repeat(default_camera_to_world()[None], num_frames, 0)
        c2w = np.asarray(self.camera_to_world, dtype=np.float64)
        if len(c2w) == 1:
            return np.repeat(c2w, num_frames, 0)
        if len(c2w) < num_frames:
            raise SourceError(self.source, f"camera_to_world holds {len(c2w)} poses for a clip of {num_frames} frames "
                              "(give one pose for a still camera or one per protocol frame)")
        return c2w[:num_frames]

    def mujoco_poses(self, num_frames: int) -> tuple[np.ndarray, np.ndarray]:
        """(pos (T, 3), mat (T, 3, 3)) of a MuJoCo camera (x right, y up, looking along -z)."""
        poses = self.poses(num_frames)
        return poses[:, :3, 3].copy(), poses[:, :3, :3] @ MJ_FROM_CV

    def to_rows(self, num_frames: int) -> np.ndarray:
        """(T, 12) stored camera rows of the MuJoCo camera for every frame (see `camera_to_row`)."""
        return camera_to_row(*self.mujoco_poses(num_frames))

    @classmethod
    def from_rows(cls, rows: np.ndarray, fovy_deg: float, robot_bases: dict[str, np.ndarray] | None = None,
                  spec: ClipSpec = PROTOCOL, source: str = "camera rows") -> Calibration:
        """The calibration of stored camera rows (T, 12) with a vertical field of view, at the protocol's frame size."""
        pos, mat = camera_from_row(np.atleast_2d(rows))
        c2w = np.tile(np.eye(4), (len(pos), 1, 1))
        c2w[:, :3, 3] = pos
        c2w[:, :3, :3] = mat @ MJ_FROM_CV  # MJ_FROM_CV is its own inverse
        fy = 0.5 * spec.height / math.tan(math.radians(float(fovy_deg)) / 2)
        return cls(spec.width, spec.height, fy, fy, spec.width / 2, spec.height / 2, c2w, dict(robot_bases or {}), None,
                   [], source)

    def is_still(self) -> bool | None:
        """True when every frame has the same pose, None when the poses are not known."""
        if self.camera_to_world is None or "camera_to_world" in self.defaults:
            return None
        c2w = np.asarray(self.camera_to_world)
        return bool(np.allclose(c2w, c2w[:1], atol=1e-6))

    def robot_base(self, hand: str) -> np.ndarray:
        """(7,) base pose of the arm that plays ``hand`` (``"right"`` / ``"left"``)."""
        if hand in self.robot_bases:
            return np.asarray(self.robot_bases[hand], dtype=np.float64)
        return np.asarray(DEFAULT_SHOULDERS[hand], dtype=np.float64)

    def to_protocol(self, spec: ClipSpec = PROTOCOL) -> Calibration:
        """The same camera after the protocol's resize-to-cover and centre crop."""
        if (self.width, self.height) == (spec.width, spec.height):
            return self
        scale = max(spec.width / self.width, spec.height / self.height)
        new_w, new_h = max(spec.width, math.ceil(self.width * scale - 1e-9)), max(spec.height, math.ceil(self.height * scale - 1e-9))
        x0, y0 = (new_w - spec.width) // 2, (new_h - spec.height) // 2
        sx, sy = new_w / self.width, new_h / self.height
        return Calibration(spec.width, spec.height, self.fx * sx, self.fy * sy, self.cx * sx - x0, self.cy * sy - y0,
                           self.camera_to_world, dict(self.robot_bases), self.distortion, list(self.defaults), self.source)

    # ---- JSON (cam.json and meta["calibration"]) ---------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"format": FORMAT, "version": VERSION, "width": self.width, "height": self.height,
                               "fx": self.fx, "fy": self.fy, "cx": self.cx, "cy": self.cy, "defaults": self.defaults,
                               "source": self.source}
        if self.distortion is not None:
            out["distortion"] = list(self.distortion)
        if self.camera_to_world is not None:
            out["camera_to_world"] = np.round(np.asarray(self.camera_to_world), 6).tolist()
        if self.robot_bases:
            out["robot_bases"] = {k: np.round(np.asarray(v), 6).tolist() for k, v in self.robot_bases.items()}
        return out

    @classmethod
    def from_dict(cls, raw: dict[str, Any], where: str | Path = "cam.json") -> Calibration:
        def bad(reason: str) -> SourceError:
            return SourceError(where, f"{reason} (the format is documented in h2r_bench/calibration.py)")

        if not isinstance(raw, dict):
            raise bad("must hold a JSON object")
        if raw.get("format", FORMAT) != FORMAT:
            raise bad(f"format {raw.get('format')!r}, expected {FORMAT!r}")
        try:
            width, height = int(raw["width"]), int(raw["height"])
        except (KeyError, TypeError, ValueError):
            raise bad("needs integer 'width' and 'height' (the image the intrinsics refer to)") from None
        if width <= 0 or height <= 0:
            raise bad(f"width and height must be positive, got {width} x {height}")
        defaults = list(raw.get("defaults", []))
        if all(k in raw for k in ("fx", "fy", "cx", "cy")):
            fx, fy, cx, cy = (float(raw[k]) for k in ("fx", "fy", "cx", "cy"))
        elif "fovy_deg" in raw:
            fovy = float(raw["fovy_deg"])
            if not 1.0 < fovy < 179.0:
                raise bad(f"fovy_deg must lie in (1, 179), got {fovy}")
            fy = 0.5 * height / math.tan(math.radians(fovy) / 2)
            fx, cx, cy = fy, width / 2, height / 2
        else:
            raise bad("needs the intrinsics: 'fx', 'fy', 'cx', 'cy' or 'fovy_deg'")
        if fx <= 0 or fy <= 0:
            raise bad(f"focal lengths must be positive, got fx={fx}, fy={fy}")
        c2w = raw.get("camera_to_world")
        if c2w is not None:
            c2w = np.asarray(c2w, dtype=np.float64)
            if c2w.shape == (4, 4):
                c2w = c2w[None]
            if c2w.ndim != 3 or c2w.shape[1:] != (4, 4):
                raise bad(f"camera_to_world must be one 4x4 or a list of 4x4, got shape {c2w.shape}")
            if not np.allclose(c2w[:, :3, :3] @ c2w[:, :3, :3].transpose(0, 2, 1), np.eye(3), atol=1e-3):
                raise bad("camera_to_world rotations are not orthonormal")
        bases = {}
        for hand, pose in (raw.get("robot_bases") or {}).items():
            if hand not in DEFAULT_SHOULDERS:
                raise bad(f"robot_bases keys are 'right' and 'left', got {hand!r}")
            pose = np.asarray(pose, dtype=np.float64)
            if pose.shape != (7,):
                raise bad(f"robot_bases.{hand} must be [x, y, z, qw, qx, qy, qz], got shape {pose.shape}")
            bases[hand] = pose
        dist = raw.get("distortion")
        for part, known in (("camera_to_world", c2w is not None), ("robot_bases", bool(bases))):
            if not known and part not in defaults:
                defaults.append(part)
        return cls(width, height, fx, fy, cx, cy, c2w, bases, None if dist is None else [float(v) for v in dist],
                   defaults, str(raw.get("source", Path(where).name)))


MAX_CAMERA_BYTES = 16 * 2**20  # per-frame poses of a long source video fit many times over


def load_camera(path: str | Path) -> Calibration:
    """Read a ``cam.json``; a missing or malformed file raises :class:`SourceError` naming it."""
    path = Path(path)
    if not path.is_file():
        raise SourceError(path, "camera file does not exist (pass --camera cam.json; format in h2r_bench/calibration.py)")
    from h2r_bench import safejson

    try:
        raw = safejson.loads(safejson.read_capped(path, MAX_CAMERA_BYTES))  # a user's file: bounded before it is read
    except safejson.JSONProblems as err:
        raise SourceError(path, err.problems[0].removeprefix("(file): ")) from None
    return Calibration.from_dict(raw, path)


def default_calibration(width: int = PROTOCOL.width, height: int = PROTOCOL.height, fovy_deg: float = DEFAULT_FOVY_DEG) -> Calibration:
    """Nothing known: the documented default field of view, camera pose and shoulder bases."""
    fy = 0.5 * height / math.tan(math.radians(fovy_deg) / 2)
    return Calibration(width, height, fy, fy, width / 2, height / 2, None, {}, None,
                       ["intrinsics", "camera_to_world", "robot_bases"], "default")


def sim_calibration(meta: dict[str, Any], camera_poses: np.ndarray | None, spec: ClipSpec = PROTOCOL) -> Calibration | None:
    """Calibration of a sim clip from its recipe: fovy, the per-frame MuJoCo camera poses, the Panda's base."""
    fovy = meta.get("camera_fovy")
    if fovy is None or camera_poses is None:
        return None
    hand = (meta.get("hands") or ["right"])[0]
    return Calibration.from_rows(camera_poses, float(fovy), {hand: np.array([*SIM_ROBOT_BASE, 1.0, 0.0, 0.0, 0.0])},
                                 spec, "sim recipe")


def clip_calibration(meta: dict[str, Any], extras: dict[str, np.ndarray]) -> Calibration | None:
    """A clip's calibration: ``meta["calibration"]`` (cam.json format) or the sim recipe; None when unknown."""
    if meta.get("calibration"):
        return Calibration.from_dict(meta["calibration"], "clip metadata").to_protocol()
    if meta.get("source") == "sim":
        return sim_calibration(meta, extras.get("camera_poses"))
    return None
