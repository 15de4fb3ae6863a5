"""EPIC-Fields cameras -> the calibration of each EPIC protocol clip (``data convert epic --fields DIR``).

Format read (``DIR/<video_id>.json``, one per video, as released by EPIC-Fields and read by its
``tools/`` in ``epic-kitchens/epic-fields-code``)::

    {
      "camera": {"id": 1, "model": "OPENCV", "width": 456, "height": 256,
                 "params": [fx, fy, cx, cy, k1, k2, p1, p2]},        # "PINHOLE": [fx, fy, cx, cy]
      "images": {"frame_0000000123.jpg": [qw, qx, qy, qz, tx, ty, tz], ...},
      "points": [[x, y, z, r, g, b], ...]                              # not read
    }

``images`` may also be the README's list form ``[[qw, qx, qy, qz, tx, ty, tz, "frame_..."], ...]``.
A frame name's number is the 1-based index of the frame in the 50/60 FPS source video (the
EPIC-KITCHENS ``rgb_frames``); only a subset of frames is registered. Each pose is COLMAP's
world-to-camera: ``x_cam = R(q) X + t``, camera axes x right, y down, z forward (OpenCV's).

What is written into ``meta["calibration"]`` (the ``cam.json`` format of ``h2r_bench.calibration``):

* **intrinsics**: the 456 x 256 image is EPIC's frames resized (not cropped) from the video, so
  fx, cx scale by ``W / 456`` and fy, cy by ``H / 256`` to the video's W x H, then take the protocol's
  resize-to-cover and centre crop (:meth:`Calibration.to_protocol`: the same scale, minus the crop
  offset). Pixel centres sit at +0.5 in both COLMAP and h2r-bench, so no half-pixel shift.
* **distortion**: k1, k2, p1, p2 act on normalised image coordinates, which resizing and cropping do
  not change: stored unchanged as ``distortion`` (recorded, frames are not undistorted).
* **extrinsics**: protocol frame k uses the source frame the converter picked (nearest to
  ``start + k/8`` s). Its camera-to-world is ``inv([R|t])``, then re-anchored so frame 0 sits at the
  documented default camera pose (``calibration.default_camera_to_world``, where the default robot
  shoulders make sense): ``c2w_k = A @ inv(w2c_k)`` with ``A = D @ w2c_0``. ``A`` is stored as
  ``meta["epic_fields"]["world_from_colmap"]``, so a point X of the reconstruction is ``A @ X`` in
  the clip's world. Lengths keep the reconstruction's scale (COLMAP's, not metres).
* **missing frames**: an unregistered source frame is interpolated (rotation slerp, camera centre
  linear) between the registered frames either side when both lie within ``MAX_GAP_S``; otherwise the
  clip keeps the intrinsics and drops every per-frame pose (``camera_to_world`` is then a default).

``meta["epic_fields"]`` records the file, how many frames were registered, interpolated, and why
poses were dropped. A video with no JSON in DIR gets ``default_calibration()`` (source ``default``).
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from h2r_bench.calibration import Calibration, default_calibration, default_camera_to_world
from h2r_bench.errors import SourceError
from h2r_bench.protocol import PROTOCOL, ClipSpec

FIELDS_WIDTH, FIELDS_HEIGHT = 456, 256
MAX_GAP_S = 0.5  # the longest stretch of unregistered source frames bridged by interpolation
_FRAME = re.compile(r"^frame_(\d+)\.jpg$")
_PARAMS = {"OPENCV": 8, "PINHOLE": 4}


@dataclass
class EpicFields:
    """One video's EPIC-Fields camera: intrinsics at (width, height) and w2c poses by 1-based frame index."""

    path: Path
    width: int
    height: int
    params: list[float]
    poses: dict[int, np.ndarray]  # frame index -> (7,) qw, qx, qy, qz, tx, ty, tz (world-to-camera)


def load_fields(path: str | Path) -> EpicFields:
    """Read one EPIC-Fields JSON; anything malformed raises :class:`SourceError` naming the file."""
    path = Path(path)

    def bad(reason: str) -> SourceError:
        return SourceError(path, f"{reason} (EPIC-Fields format: see h2r_bench/convert/epic_fields.py)")

    try:
        raw = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise bad(f"not readable JSON ({err})") from err
    if not isinstance(raw, dict) or not isinstance(raw.get("camera"), dict) or "images" not in raw:
        raise bad("needs an object with 'camera' and 'images'")
    cam = raw["camera"]
    if cam.get("model") not in _PARAMS:
        raise bad(f"camera model {cam.get('model')!r}; reads {' or '.join(_PARAMS)}")
    try:
        width, height = int(cam["width"]), int(cam["height"])
        params = [float(v) for v in cam["params"]]
    except (KeyError, TypeError, ValueError):
        raise bad("camera needs integer 'width', 'height' and numeric 'params'") from None
    if len(params) != _PARAMS[cam["model"]] or width <= 0 or height <= 0 or params[0] <= 0 or params[1] <= 0:
        raise bad(f"{cam['model']} camera needs {_PARAMS[cam['model']]} params with positive fx, fy and a positive size")
    images = raw["images"]
    if isinstance(images, list):  # the README's form: [qw, qx, qy, qz, tx, ty, tz, frame_name]
        try:
            images = {row[7]: row[:7] for row in images}
        except (TypeError, IndexError, KeyError):
            raise bad("'images' as a list needs rows [qw, qx, qy, qz, tx, ty, tz, frame_name]") from None
    if not isinstance(images, dict):
        raise bad("'images' must map frame names to [qw, qx, qy, qz, tx, ty, tz]")
    poses = {}
    for name, pose in images.items():
        match = _FRAME.match(str(name))
        try:
            pose = np.asarray(pose, dtype=np.float64)
        except (TypeError, ValueError):
            pose = np.empty(0)
        if not match or pose.shape != (7,) or not np.isfinite(pose).all() or np.linalg.norm(pose[:4]) < 1e-6:
            raise bad(f"image {name!r}: needs a name frame_<index>.jpg and [qw, qx, qy, qz, tx, ty, tz] with a nonzero quaternion")
        pose[:4] /= np.linalg.norm(pose[:4])
        poses[int(match.group(1))] = pose
    return EpicFields(path, width, height, params, poses)


def _rotation(quat: np.ndarray):
    from scipy.spatial.transform import Rotation

    return Rotation.from_quat(quat[[1, 2, 3, 0]])  # COLMAP (w, x, y, z) -> scipy (x, y, z, w)


def _camera_to_world(pose: np.ndarray) -> np.ndarray:
    """4x4 camera-to-world of a COLMAP world-to-camera (qw, qx, qy, qz, tx, ty, tz)."""
    rot = _rotation(pose[:4]).as_matrix()
    c2w = np.eye(4)
    c2w[:3, :3] = rot.T
    c2w[:3, 3] = -rot.T @ pose[4:]
    return c2w


def _pose_at(fields: EpicFields, index: int, max_gap: int) -> tuple[np.ndarray | None, bool]:
    """(camera-to-world, interpolated?) of source frame ``index`` (1-based); None when not recoverable."""
    if index in fields.poses:
        return _camera_to_world(fields.poses[index]), False
    before = [i for i in range(index - 1, index - max_gap - 1, -1) if i in fields.poses][:1]
    after = [i for i in range(index + 1, index + max_gap + 1) if i in fields.poses][:1]
    if not before or not after or after[0] - before[0] > max_gap:
        return None, False
    from scipy.spatial.transform import Rotation, Slerp

    lo, hi = _camera_to_world(fields.poses[before[0]]), _camera_to_world(fields.poses[after[0]])
    w = (index - before[0]) / (after[0] - before[0])
    slerp = Slerp([0.0, 1.0], Rotation.from_matrix(np.stack([lo[:3, :3], hi[:3, :3]])))
    out = np.eye(4)
    out[:3, :3] = slerp([w]).as_matrix()[0]
    out[:3, 3] = (1 - w) * lo[:3, 3] + w * hi[:3, 3]
    return out, True


def fields_calibration(fields: EpicFields, source_frames: list[int], video_size: tuple[int, int], fps: float,
                       spec: ClipSpec = PROTOCOL) -> tuple[Calibration, dict[str, Any]]:
    """Protocol-frame calibration of one clip and its record; ``source_frames`` are 0-based video frames."""
    width, height = video_size
    sx, sy = width / fields.width, height / fields.height
    fx, fy, cx, cy = fields.params[:4]
    dist = fields.params[4:8] if len(fields.params) == 8 else None
    max_gap = max(1, round(MAX_GAP_S * fps))
    c2w, interpolated, missing = [], [], []
    for k, frame in enumerate(source_frames):
        pose, interp = _pose_at(fields, frame + 1, max_gap)
        if pose is None:
            missing.append(k)
        elif interp:
            interpolated.append(k)
        c2w.append(pose)
    record: dict[str, Any] = {"file": fields.path.name, "registered_frames": len(source_frames) - len(missing) - len(interpolated),
                              "interpolated_frames": interpolated, "max_gap_s": MAX_GAP_S}
    defaults = ["robot_bases"]
    poses = None
    if missing:
        defaults.append("camera_to_world")
        record["poses_dropped"] = (f"protocol frames {missing} have no registered source frame within {MAX_GAP_S} s "
                                   "on both sides; intrinsics kept, per-frame poses dropped")
    else:
        anchor = default_camera_to_world() @ np.linalg.inv(c2w[0])  # A: reconstruction -> clip world
        poses = np.stack([anchor @ p for p in c2w])
        record["world_from_colmap"] = np.round(anchor, 9).tolist()
    calib = Calibration(width, height, fx * sx, fy * sy, cx * sx, cy * sy, poses, {}, dist, defaults, "epic-fields")
    return calib.to_protocol(spec), record


def fallback_calibration(video_id: str, folder: Path, spec: ClipSpec = PROTOCOL) -> tuple[Calibration, dict[str, Any]]:
    """No ``<video_id>.json`` in the fields folder: the documented default field of view, recorded."""
    return default_calibration(spec.width, spec.height), {"file": None, "reason": f"no {video_id}.json in {folder}"}
