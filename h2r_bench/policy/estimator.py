"""The pose estimator: a robot video -> the gripper's trajectory -> the actions that make the env follow it.

Per frame, ``KeypointNet`` finds the Panda's keypoints (`kinematics.KEYPOINTS`); the kinematic fit
(`kinematics.PandaKinematics.fit`) turns them, with the clip's known camera, into joint angles and a
finger opening, warm-started from the previous frame (the first from the rest posture every sim clip
starts in). Each keypoint counts by the net's confidence: its in-frame probability over its
heatmap's spread. The grip site's position is then smoothed over time (Savitzky-Golay, 5 frames, order
2), its yaw unwrapped, and the orientation rebuilt as the sim tasks' top-down grasp
``rot_z(yaw) @ DOWN``. The gripper command of a frame is "close" when the fitted opening is below
``CLOSE_BELOW`` (the open gripper measures 8 cm).

Weights ship as safetensors beside this module (``weights/keypointnet-sim-h2r.safetensors``, trained
by the command recorded in their metadata); ``load_estimator(path)`` reads another file.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from h2r_bench.errors import WeightsUnavailableError

WEIGHTS_DIR = Path(__file__).parent / "weights"
DEFAULT_WEIGHTS = WEIGHTS_DIR / "keypointnet-sim-h2r.safetensors"
FORMAT = "h2r-bench.keypointnet/1"
CLOSE_BELOW = 0.07  # m: finger opening below which the gripper is commanded closed
SMOOTH_WINDOW = 5


@dataclass
class Trajectory:
    """Per-frame gripper trajectory: ``pos`` (T, 3) m, ``yaw`` (T,) rad, ``quat`` (T, 4) wxyz, ``opening`` (T,) m."""

    pos: np.ndarray
    yaw: np.ndarray
    quat: np.ndarray
    opening: np.ndarray

    def actions(self) -> np.ndarray:
        """(T, 7) in the dataset's ``action`` convention: target position, rotation vector, gripper close (0/1)."""
        from h2r_bench.envs.geometry import rot_z, rotvec_from_mat
        from h2r_bench.envs.robot import DOWN

        rotvec = np.stack([rotvec_from_mat(rot_z(y) @ DOWN) for y in self.yaw])
        close = (self.opening < CLOSE_BELOW).astype(np.float64)
        return np.concatenate([self.pos, rotvec, close[:, None]], 1)


def save_weights(path: Path, net, meta: dict) -> Path:
    """One safetensors file: the net's tensors; its config and ``meta`` as JSON metadata."""
    from safetensors.torch import save_file

    tensors = {k: v.detach().contiguous() for k, v in net.state_dict().items()}
    metadata = {"format": FORMAT, "config": json.dumps(net.config.to_dict()), "meta": json.dumps(meta)}
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        save_file(tensors, str(tmp), metadata=metadata)
        from h2r_bench.atomic import current_umask

        os.chmod(tmp, 0o666 & ~current_umask())
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


def smooth_trajectory(pos: np.ndarray, yaw: np.ndarray, opening: np.ndarray) -> Trajectory:
    """Savitzky-Golay on the positions, yaw unwrapped onto the branch nearest 0 at the start, top-down orientation."""
    from scipy.signal import savgol_filter

    from h2r_bench.envs.geometry import quat_from_mat, rot_z
    from h2r_bench.envs.robot import DOWN

    pos = np.asarray(pos, dtype=np.float64)
    if len(pos) >= SMOOTH_WINDOW:
        pos = savgol_filter(pos, SMOOTH_WINDOW, 2, axis=0)
    yaw = np.unwrap(2 * np.asarray(yaw, dtype=np.float64)) / 2  # a parallel-jaw gripper repeats every half turn
    yaw -= np.pi * np.round(yaw[0] / np.pi)
    quat = np.stack([quat_from_mat(rot_z(y) @ DOWN) for y in yaw])
    return Trajectory(pos, yaw, quat, np.clip(np.asarray(opening, dtype=np.float64), 0.0, 0.08))


class KeypointEstimator:
    """``estimate(video, camera_poses)`` -> :class:`Trajectory`; ``meta`` says what the weights were trained on."""

    def __init__(self, net, meta: dict, path: Path | None = None, kinematics=None):
        self.net = net.eval()
        self.meta = meta
        self.path = path
        self._kin = kinematics

    @property
    def camera(self) -> str:
        return self.meta.get("camera", "fixed")

    @property
    def kinematics(self):
        if self._kin is None:
            from h2r_bench.policy.kinematics import PandaKinematics

            self._kin = PandaKinematics(self.net.config.full_width, self.net.config.full_height)
        return self._kin

    def info(self) -> dict:
        import hashlib

        shipped = self.path is not None and Path(self.path).resolve() == DEFAULT_WEIGHTS.resolve()
        where = f"h2r_bench/policy/weights/{DEFAULT_WEIGHTS.name} (shipped)" if shipped else str(self.path)
        digest = "sha256:" + hashlib.sha256(Path(self.path).read_bytes()).hexdigest() if self.path else None
        return {"weights": where if self.path else None, "sha256": digest, "trained_on": self.meta.get("split"),
                "camera": self.camera, "method": "keypoints + kinematic fit", "held_out": self.meta.get("val"),
                "command": self.meta.get("command")}

    def keypoints(self, frames) -> tuple[np.ndarray, np.ndarray]:
        """Net-sized frames (T, 3, h, w) (uint8, or float in [0, 1]) -> keypoints (T, K, 2) px and fit weights (T, K)."""
        import torch

        x = torch.as_tensor(frames)
        x = x.float() / 255 if x.dtype == torch.uint8 else x.float()
        with torch.no_grad():
            outs = [self.net(x[i : i + 16]) for i in range(0, len(x), 16)]
        uv = torch.cat([o.uv for o in outs]).numpy().astype(np.float64)
        spread = torch.cat([o.spread for o in outs]).numpy().astype(np.float64)
        inside = torch.sigmoid(torch.cat([o.inside for o in outs])).numpy().astype(np.float64)
        return uv, inside * (4.0 / np.maximum(spread, 4.0)) ** 2

    def estimate_prepared(self, frames, camera_poses: np.ndarray, fovy: float | None = None) -> Trajectory:
        from h2r_bench.envs.robot import GRIPPER_OPEN, REST_QPOS
        from h2r_bench.policy.kinematics import grip_yaw

        uv, weights = self.keypoints(frames)
        kin = self.kinematics
        if fovy is not None:
            kin.fovy = float(fovy)
        q, opening = REST_QPOS.copy(), 2 * GRIPPER_OPEN
        pos, yaw, open_ = [], [], []
        for t in range(len(uv)):
            fit = kin.fit(uv[t], camera_poses[t], q, opening, weights[t], iterations=30 if t == 0 else 12)
            q, opening = fit.q, fit.opening
            pos.append(fit.pos)
            yaw.append(grip_yaw(fit.mat))
            open_.append(fit.opening)
        return smooth_trajectory(np.stack(pos), np.array(yaw), np.array(open_))

    def estimate(self, video: np.ndarray, camera_poses: np.ndarray, fovy: float | None = None) -> Trajectory:
        """A robot video (T, H, W, 3) uint8 and its camera (T, 12 rows as stored with sim clips) -> trajectory."""
        from h2r_bench.policy.net import prepare

        if len(camera_poses) != len(video):
            raise ValueError(f"{len(video)} frames but {len(camera_poses)} camera poses")
        return self.estimate_prepared(prepare(video, self.net.config), camera_poses, fovy)


class LabelPoses:
    """Calibration only: the split's ground-truth ``eef_pose`` / ``gripper`` in place of what a video shows.

    Executing these measures the controller's own ceiling (trajectory -> actions -> physics), apart
    from the estimator's errors; ``h2r-bench execute --estimator labels``. Never a method's score.
    """

    camera = "any"
    path = None
    meta = {"split": None}

    def __init__(self, split_root: Path):
        self.root = Path(split_root)
        self.clip_id: str | None = None

    def info(self) -> dict:
        return {"weights": None, "trained_on": None, "camera": "any", "labels": True,
                "note": "ground-truth eef_pose/gripper of the split, not read from the video (controller ceiling)"}

    def estimate(self, video: np.ndarray, camera_poses: np.ndarray | None = None, fovy: float | None = None) -> Trajectory:
        from h2r_bench.dataset.layout import load_extras
        from h2r_bench.policy.kinematics import grip_yaws

        extras = load_extras(self.root, self.clip_id, keys=("eef_pose", "gripper"))
        pose = extras["eef_pose"].astype(np.float64)
        yaw = np.unwrap(2 * grip_yaws(pose[:, 3:7])) / 2
        return Trajectory(pose[:, :3], yaw, pose[:, 3:7], extras["gripper"].astype(np.float64))


def load_estimator(path: str | Path | None = None) -> KeypointEstimator:
    """The estimator of a safetensors file (default: the shipped weights)."""
    from safetensors import safe_open
    from safetensors.torch import load_file

    from h2r_bench.errors import H2RError
    from h2r_bench.policy.net import KeypointNet, KeypointNetConfig

    path = Path(path) if path else DEFAULT_WEIGHTS
    if not path.is_file():
        raise WeightsUnavailableError(
            "pose estimator", path, "Train it with `OMP_NUM_THREADS=1 python -m h2r_bench.policy.train --split sim-h2r/train "
            f"--out {path}` or pass --estimator PATH."
        )
    try:
        with safe_open(str(path), framework="pt") as f:
            metadata = f.metadata() or {}
    except Exception as err:  # safetensors raises its own error types for a damaged header
        raise H2RError(f"{path}: not a safetensors file ({err})") from err
    if metadata.get("format") != FORMAT:
        raise H2RError(f"{path}: not a KeypointNet weights file (metadata format {metadata.get('format')!r}, "
                       f"expected {FORMAT!r})")
    net = KeypointNet(KeypointNetConfig.from_dict(json.loads(metadata["config"])))
    net.load_state_dict(load_file(str(path)))
    return KeypointEstimator(net, json.loads(metadata["meta"]), path)
