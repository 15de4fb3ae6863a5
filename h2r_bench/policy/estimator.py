"""The pose estimator: a robot video -> the gripper's trajectory -> the actions that make the env follow it.

Per frame, ``KeypointNet`` finds the Panda's keypoints (`kinematics.KEYPOINTS`); the kinematic fit
(`kinematics.PandaKinematics.fit`) turns them, with the clip's known camera, into joint angles and a
finger opening, warm-started from the previous frame (the first from the rest posture every sim clip
starts in). Each keypoint counts by the net's confidence: its in-frame probability over its
heatmap's spread. Where the weights hold a ``GripNet`` (`grip`), it re-reads the opening from a
full-resolution crop around the fitted gripper, which the half-resolution keypoints are too coarse
for. The grip site's position is then smoothed over time (Savitzky-Golay, 5 frames, order 2), its yaw
unwrapped, the opening median-filtered over 3 frames, and the orientation rebuilt as the sim tasks'
top-down grasp ``rot_z(yaw) @ DOWN``. The gripper command of a frame is "close" when the opening is
below ``CLOSE_BELOW`` (the open gripper measures 8 cm, one closed on a cup 6.4 cm). A frame counts as
showing a gripper (``Trajectory.found``) when the grip-site heatmap's spread is below ``FOUND_SPREAD_PX``
(16 px: on 820 ground-truth frames of sim-h2r/test it is at most 11.5 px, on the same frames' human
videos at least 13.2 px and above 18.8 px in 99% of them); its in-frame logit cannot tell, since every
training frame showed the gripper.

Weights ship as one safetensors file per camera rig beside this module (``weights/estimator-sim-h2r.safetensors``
for the fixed camera, ``weights/estimator-sim-epic.safetensors`` for the egocentric one; tensors
``keypoints.*`` and ``grip.*``, trained by the commands recorded in their metadata);
``load_estimator(path)`` reads another file.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from h2r_bench.errors import WeightsUnavailableError

WEIGHTS_DIR = Path(__file__).parent / "weights"
SHIPPED = {"fixed": WEIGHTS_DIR / "estimator-sim-h2r.safetensors", "egocentric": WEIGHTS_DIR / "estimator-sim-epic.safetensors"}
DEFAULT_WEIGHTS = SHIPPED["fixed"]
FORMAT = "h2r-bench.pose-estimator/2"  # tensors "<part>.<name>"; metadata configs[part], meta
PARTS = ("keypoints", "grip")
CLOSE_BELOW = 0.07  # m: finger opening below which the gripper is commanded closed
FOUND_SPREAD_PX = 16.0  # grip-site heatmap spread (full-size px) below which a frame shows a gripper
SMOOTH_WINDOW = 5
CHUNK = 16  # frames per forward of the keypoint net (and per resize): bounds the memory a read holds


@dataclass
class Trajectory:
    """Per-frame gripper trajectory: ``pos`` (T, 3) m, ``yaw`` (T,) rad, ``quat`` (T, 4) wxyz, ``opening`` (T,) m;
    ``found`` (T,) bool: the frame shows a gripper (None where unknown, e.g. recorded labels)."""

    pos: np.ndarray
    yaw: np.ndarray
    quat: np.ndarray
    opening: np.ndarray
    found: np.ndarray | None = None

    @property
    def shows_gripper(self) -> np.ndarray:
        """(T,) bool: ``found``, or every frame where it is unknown (a read of recorded labels)."""
        return self.found if self.found is not None else np.ones(len(self.pos), bool)

    def actions(self) -> np.ndarray:
        """(T, 7) in the dataset's ``action`` convention: target position, rotation vector, gripper close (0/1)."""
        from h2r_bench.envs.geometry import rot_z, rotvec_from_mat
        from h2r_bench.envs.robot import DOWN

        rotvec = np.stack([rotvec_from_mat(rot_z(y) @ DOWN) for y in self.yaw])
        close = (self.opening < CLOSE_BELOW).astype(np.float64)
        return np.concatenate([self.pos, rotvec, close[:, None]], 1)


def save_weights(path: Path, nets: dict, meta: dict) -> Path:
    """One safetensors file: each part's tensors under ``<part>.``; the parts' configs and ``meta`` as JSON metadata."""
    from safetensors.torch import save_file

    unknown = set(nets) - set(PARTS)
    if "keypoints" not in nets or unknown:
        raise ValueError(f"parts {sorted(nets)}: need 'keypoints', may add 'grip'")
    tensors = {f"{part}.{k}": v.detach().contiguous() for part, net in nets.items() for k, v in net.state_dict().items()}
    configs = {part: net.config.to_dict() for part, net in nets.items()}
    metadata = {"format": FORMAT, "configs": json.dumps(configs), "meta": json.dumps(meta)}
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


def savgol(x: np.ndarray, window: int, order: int) -> np.ndarray:
    """``scipy.signal.savgol_filter(x, window, order, axis=0, mode="interp")`` in numpy (scipy.signal costs seconds
    to import: the evaluator reads trajectories): a least-squares polynomial over each centred window, and over the
    first and last windows for the edge samples."""
    x = np.asarray(x, dtype=np.float64)
    half = window // 2
    t = np.arange(-half, half + 1, dtype=np.float64)
    basis = np.vander(t, order + 1, increasing=True)  # (window, order + 1)
    fit = np.linalg.pinv(basis)  # (order + 1, window): polynomial coefficients from a window's samples
    centre = fit[0]  # the fitted value at t = 0
    out = np.empty_like(x)
    for i in range(half, len(x) - half):
        out[i] = np.tensordot(centre, x[i - half : i + half + 1], axes=(0, 0))
    for edge, rows in ((slice(0, window), range(half)), (slice(len(x) - window, len(x)), range(len(x) - half, len(x)))):
        coeffs = np.tensordot(fit, x[edge], axes=(1, 0))  # (order + 1, ...)
        start = edge.start
        for i in rows:
            out[i] = np.tensordot(basis[i - start], coeffs, axes=(0, 0))
    return out


def smooth_trajectory(pos: np.ndarray, yaw: np.ndarray, opening: np.ndarray, found: np.ndarray | None = None) -> Trajectory:
    """Savitzky-Golay on the positions, yaw unwrapped onto the branch nearest 0 at the start, top-down orientation."""
    from h2r_bench.envs.geometry import quat_from_mat, rot_z
    from h2r_bench.envs.robot import DOWN

    pos = np.asarray(pos, dtype=np.float64)
    if len(pos) >= SMOOTH_WINDOW:
        pos = savgol(pos, SMOOTH_WINDOW, 2)
    yaw = np.unwrap(2 * np.asarray(yaw, dtype=np.float64)) / 2  # a parallel-jaw gripper repeats every half turn
    yaw -= np.pi * np.round(yaw[0] / np.pi)
    quat = np.stack([quat_from_mat(rot_z(y) @ DOWN) for y in yaw])
    opening = np.clip(np.asarray(opening, dtype=np.float64), 0.0, 0.08)
    if len(opening) >= 3:  # a lone misread frame must not toggle the gripper
        from scipy.ndimage import median_filter

        opening = median_filter(opening, size=3, mode="nearest")
    return Trajectory(pos, yaw, quat, opening, None if found is None else np.asarray(found, bool))


def trajectory_of(fits: list, opening: np.ndarray | None = None, found: np.ndarray | None = None) -> Trajectory:
    """The smoothed trajectory of per-frame fits; ``opening`` (T,) m replaces the fitted one when given."""
    from h2r_bench.policy.kinematics import grip_yaw

    opening = np.array([f.opening for f in fits]) if opening is None else opening
    return smooth_trajectory(np.stack([f.pos for f in fits]), np.array([grip_yaw(f.mat) for f in fits]), opening, found)


class KeypointEstimator:
    """``estimate(video, camera_poses)`` -> :class:`Trajectory`; ``meta`` says what the weights were trained on."""

    def __init__(self, net, meta: dict, path: Path | None = None, kinematics=None, grip=None):
        import torch

        self.net = net.eval().to(memory_format=torch.channels_last)  # ~1.35x faster convolutions on CPU
        self.grip = grip.eval() if grip is not None else None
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

        shipped = self.path is not None and Path(self.path).resolve() in {p.resolve() for p in SHIPPED.values()}
        where = f"h2r_bench/policy/weights/{Path(self.path).name} (shipped)" if shipped else str(self.path)
        digest = "sha256:" + hashlib.sha256(Path(self.path).read_bytes()).hexdigest() if self.path else None
        grip = self.meta.get("grip", {})
        return {"weights": where if self.path else None, "sha256": digest, "trained_on": self.meta.get("split"),
                "camera": self.camera, "method": "keypoints + kinematic fit" + (" + grip crop" if self.grip else ""),
                "opening": "GripNet on a full-resolution crop" if self.grip else "kinematic fit (no grip head in the weights)",
                "held_out": self.meta.get("val"), "grip_held_out": grip.get("val"),
                "command": self.meta.get("command"), "grip_command": grip.get("command")}

    def keypoints(self, frames, with_spread: bool = False):
        """Net-sized frames (T, 3, h, w) (uint8, or float in [0, 1]) -> keypoints (T, K, 2) px and fit weights (T, K)
        (and the heatmaps' spreads (T, K) px with ``with_spread``)."""
        import torch

        x = torch.as_tensor(frames)
        x = x.float() / 255 if x.dtype == torch.uint8 else x.float()
        with torch.inference_mode():
            outs = [self.net(x[i : i + CHUNK].contiguous(memory_format=torch.channels_last))
                    for i in range(0, len(x), CHUNK)]
        uv = torch.cat([o.uv for o in outs]).numpy().astype(np.float64)
        spread = torch.cat([o.spread for o in outs]).numpy().astype(np.float64)
        inside = torch.sigmoid(torch.cat([o.inside for o in outs])).numpy().astype(np.float64)
        weights = inside * (4.0 / np.maximum(spread, 4.0)) ** 2
        return (uv, weights, spread) if with_spread else (uv, weights)

    def fit(self, frames, camera_poses: np.ndarray, fovy: float | None = None, keypoints=None) -> list:
        """Net-sized frames -> one `kinematics.Fit` per frame, each warm-started from the one before."""
        from h2r_bench.envs.robot import GRIPPER_OPEN, REST_QPOS

        uv, weights = keypoints if keypoints is not None else self.keypoints(frames)
        kin = self.kinematics
        if fovy is not None:
            kin.fovy = float(fovy)
        q, opening, fits = REST_QPOS.copy(), 2 * GRIPPER_OPEN, []
        for t in range(len(uv)):
            fit = kin.fit(uv[t], camera_poses[t], q, opening, weights[t], iterations=30 if t == 0 else 12)
            q, opening = fit.q, fit.opening
            fits.append(fit)
        return fits

    def estimate(self, video: np.ndarray, camera_poses: np.ndarray, fovy: float | None = None) -> Trajectory:
        """A robot video (T, H, W, 3) uint8 and its camera (T, 12 rows as stored with sim clips) -> trajectory."""
        from h2r_bench.policy.net import prepare

        from h2r_bench.policy.kinematics import KEYPOINTS

        if len(camera_poses) != len(video):
            raise ValueError(f"{len(video)} frames but {len(camera_poses)} camera poses")
        import torch

        small = torch.cat([prepare(video[i : i + CHUNK], self.net.config) for i in range(0, len(video), CHUNK)])
        uv, weights, spread = self.keypoints(small, with_spread=True)  # full-size float frames held CHUNK at a time
        found = spread[:, KEYPOINTS.index("gripper0_grip_site")] < FOUND_SPREAD_PX
        fits = self.fit(None, camera_poses, fovy, keypoints=(uv, weights))
        opening = None
        if self.grip is not None:
            from h2r_bench.policy.grip import crop_geometry, read_openings

            geometry = crop_geometry(self.kinematics, np.stack([f.q for f in fits]), camera_poses, self.grip.config)
            opening = read_openings(self.grip, video, geometry)
        return trajectory_of(fits, opening, found)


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


def load_estimator(path: str | Path | None = None, camera: str = "fixed") -> KeypointEstimator:
    """The estimator of a safetensors file (default: the shipped weights for ``camera``'s rig)."""
    from safetensors import safe_open
    from safetensors.torch import load_file

    from h2r_bench.errors import H2RError
    from h2r_bench.policy.grip import GripNet, GripNetConfig
    from h2r_bench.policy.net import KeypointNet, KeypointNetConfig

    path = Path(path) if path else SHIPPED.get(camera, WEIGHTS_DIR / f"estimator-{camera}.safetensors")
    if not path.is_file():
        split = {"fixed": "sim-h2r/train", "egocentric": "sim-epic/train"}.get(camera, "sim-h2r/train")
        raise WeightsUnavailableError(
            "pose estimator", path, f"Train it with `OMP_NUM_THREADS=1 python -m h2r_bench.policy.train --split {split} "
            f"--steps 2400 --out K.safetensors`, then `python -m h2r_bench.policy.train_grip --split {split} "
            f"--keypoints K.safetensors --out {path}`, or pass --estimator PATH."
        )
    try:
        with safe_open(str(path), framework="pt") as f:
            metadata = f.metadata() or {}
    except Exception as err:  # safetensors raises its own error types for a damaged header
        raise H2RError(f"{path}: not a safetensors file ({err})") from err
    if metadata.get("format") != FORMAT:
        raise H2RError(f"{path}: not a pose-estimator weights file (metadata format {metadata.get('format')!r}, "
                       f"expected {FORMAT!r})")
    configs, tensors = json.loads(metadata["configs"]), load_file(str(path))
    nets = {}
    for part, (cls, config_cls) in {"keypoints": (KeypointNet, KeypointNetConfig), "grip": (GripNet, GripNetConfig)}.items():
        if part in configs:
            nets[part] = cls(config_cls.from_dict(configs[part]))
            prefix = f"{part}."
            nets[part].load_state_dict({k[len(prefix):]: v for k, v in tensors.items() if k.startswith(prefix)})
    return KeypointEstimator(nets["keypoints"], json.loads(metadata["meta"]), path, grip=nets.get("grip"))
