"""``PoseEstimator``: a robot video -> the gripper's trajectory -> the actions that make the env follow it.

Per frame, ``PoseNet`` reads the grip-site position, its yaw (modulo a half turn: a parallel-jaw
gripper looks the same turned by 180 degrees) and the finger opening. The trajectory is then
smoothed over time (Savitzky-Golay, 5 frames, order 2, on position and on ``cos/sin 2 yaw``), the yaw
is unwrapped so it never jumps by a half turn, and the orientation is rebuilt as the sim tasks'
top-down grasp ``rot_z(yaw) @ DOWN`` (the estimator does not read tilt). The gripper command of a
frame is "close" when the estimated opening is below ``CLOSE_BELOW`` (the open gripper measures 8 cm).

Weights ship as safetensors beside this module (``weights/posenet-sim-h2r.safetensors``, trained by
the command recorded in their metadata); ``load_estimator(path)`` reads another file.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from h2r_bench.errors import WeightsUnavailableError

WEIGHTS_DIR = Path(__file__).parent / "weights"
DEFAULT_WEIGHTS = WEIGHTS_DIR / "posenet-sim-h2r.safetensors"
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


def save_weights(path: Path, net, mean: np.ndarray, std: np.ndarray, meta: dict) -> Path:
    """One safetensors file: the net's tensors, the target normalization; config and ``meta`` as JSON metadata."""
    import torch
    from safetensors.torch import save_file

    tensors = {k: v.detach().contiguous() for k, v in net.state_dict().items()}
    tensors["target_mean"] = torch.as_tensor(mean, dtype=torch.float32)
    tensors["target_std"] = torch.as_tensor(std, dtype=torch.float32)
    metadata = {"format": "h2r-bench.posenet/1", "config": json.dumps(net.config.to_dict()), "meta": json.dumps(meta)}
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        save_file(tensors, str(tmp), metadata=metadata)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


class PoseEstimator:
    """``estimate(video)`` -> :class:`Trajectory`; ``meta`` says what the weights were trained on."""

    def __init__(self, net, mean: np.ndarray, std: np.ndarray, meta: dict, path: Path | None = None):
        self.net = net.eval()
        self.mean, self.std = mean, std
        self.meta = meta
        self.path = path

    @property
    def camera(self) -> str:
        return self.meta.get("camera", "fixed")

    def info(self) -> dict:
        import hashlib

        shipped = self.path is not None and Path(self.path).resolve() == DEFAULT_WEIGHTS.resolve()
        where = f"h2r_bench/policy/weights/{DEFAULT_WEIGHTS.name} (shipped)" if shipped else str(self.path)
        digest = "sha256:" + hashlib.sha256(Path(self.path).read_bytes()).hexdigest() if self.path else None
        return {"weights": where if self.path else None, "sha256": digest, "trained_on": self.meta.get("split"),
                "camera": self.camera, "held_out": self.meta.get("val"), "command": self.meta.get("command")}

    def raw(self, video: np.ndarray) -> np.ndarray:
        """(T, 6) per-frame outputs: position, cos 2 yaw, sin 2 yaw, opening (no smoothing)."""
        import torch

        from h2r_bench.policy.net import prepare

        with torch.no_grad():
            x = prepare(video, self.net.config)
            out = torch.cat([self.net(x[i : i + 16]) for i in range(0, len(x), 16)]).numpy()
        return out * self.std + self.mean

    def estimate(self, video: np.ndarray) -> Trajectory:
        from scipy.signal import savgol_filter

        out = self.raw(video).astype(np.float64)
        if len(out) >= SMOOTH_WINDOW:
            out[:, :5] = savgol_filter(out[:, :5], SMOOTH_WINDOW, 2, axis=0)
        yaw = np.unwrap(np.arctan2(out[:, 4], out[:, 3])) / 2
        yaw -= np.pi * np.round(yaw[0] / np.pi)  # start on the branch nearest 0 (the rest posture's yaw)
        from h2r_bench.envs.geometry import quat_from_mat, rot_z
        from h2r_bench.envs.robot import DOWN

        quat = np.stack([quat_from_mat(rot_z(y) @ DOWN) for y in yaw])
        return Trajectory(out[:, :3], yaw, quat, np.clip(out[:, 5], 0.0, 0.08))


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

    def estimate(self, video: np.ndarray) -> Trajectory:
        from h2r_bench.dataset.layout import load_extras
        from h2r_bench.policy.train import _yaw_of_grip

        extras = load_extras(self.root, self.clip_id, keys=("eef_pose", "gripper"))
        pose = extras["eef_pose"].astype(np.float64)
        yaw = np.unwrap(2 * _yaw_of_grip(pose[:, 3:7])) / 2
        return Trajectory(pose[:, :3], yaw, pose[:, 3:7], extras["gripper"].astype(np.float64))


def load_estimator(path: str | Path | None = None) -> PoseEstimator:
    """The estimator of a safetensors file (default: the shipped weights)."""
    import torch
    from safetensors import safe_open
    from safetensors.torch import load_file

    from h2r_bench.policy.net import PoseNet, PoseNetConfig

    path = Path(path) if path else DEFAULT_WEIGHTS
    if not path.is_file():
        raise WeightsUnavailableError(
            "pose estimator", path, "Train it with `OMP_NUM_THREADS=1 python -m h2r_bench.policy.train --split sim-h2r/train "
            f"--out {path}` or pass --estimator PATH."
        )
    with safe_open(str(path), framework="pt") as f:
        metadata = f.metadata() or {}
    if metadata.get("format") != "h2r-bench.posenet/1":
        from h2r_bench.errors import H2RError

        raise H2RError(f"{path}: not a PoseNet weights file (metadata format {metadata.get('format')!r})")
    tensors = load_file(str(path))
    mean = tensors.pop("target_mean").numpy().astype(np.float64)
    std = tensors.pop("target_std").numpy().astype(np.float64)
    net = PoseNet(PoseNetConfig.from_dict(json.loads(metadata["config"])))
    net.load_state_dict(tensors)
    torch.set_grad_enabled(True)
    return PoseEstimator(net, mean, std, json.loads(metadata["meta"]), path)
