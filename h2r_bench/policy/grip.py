"""``GripNet``: the finger opening read from a full-resolution crop around the fitted gripper.

The keypoint net works at half resolution, where closing on a cup moves each fingertip by under 2 px,
so the opening the kinematic fit returns is too coarse to tell "open" from "closed on a cup". Once the
fit has placed the gripper, `crop_geometry` knows where it is in the frame, how large and how turned:
`crop` cuts a square of ``extent`` metres (at the gripper's depth) out of the full-resolution frame,
rotated so the fingers open along the crop's x axis with the hand above, and resampled to ``size``
pixels. Every crop thus shows the gripper at one scale and one orientation, and the net has only the
fingers' spacing left to read. Three more numbers tell it how the gripper is seen: the projected length
of the grip frame's x (finger) and z (approach) axes over their length face-on, and the sine of the angle
between the two projections (near 0 when the gripper is seen edge-on, fingers in line with the hand).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from h2r_bench.policy.net import JsonConfig

OPENING_MAX = 0.08  # m
VIEW = 3  # numbers per frame beside the crop (`crop_geometry`)


@dataclass(frozen=True)
class GripNetConfig(JsonConfig):
    size: int = 48  # crop side, pixels
    extent: float = 0.12  # crop side, metres at the gripper's depth
    center_z: float = 0.0  # crop centre along the grip frame's z (towards the hand), m
    channels: tuple[int, ...] = (32, 64, 96)
    hidden: int = 128


# The crop per camera rig: the egocentric head camera is nearer, so 16 cm still has about its own resolution at
# 56 px; for the fixed camera, 16 cm / 56 px was tried and read the held-out openings worse (2.0 mm against 1.6).
RIG_CONFIGS = {"fixed": GripNetConfig(), "egocentric": GripNetConfig(size=56, extent=0.16, center_z=-0.01)}


@dataclass
class CropGeometry:
    """Per frame: crop centre (T, 2) px, half side (T,) px, rotation (T,) rad, view (T, 3) (see the module)."""

    center: np.ndarray
    half: np.ndarray
    angle: np.ndarray
    view: np.ndarray

    def __getitem__(self, index) -> CropGeometry:
        """The frames ``index`` (a slice or index array) selects."""
        return CropGeometry(self.center[index], self.half[index], self.angle[index], self.view[index])

    @classmethod
    def concat(cls, parts: list[CropGeometry]) -> CropGeometry:
        return cls(*(np.concatenate([getattr(p, k) for p in parts]) for k in ("center", "half", "angle", "view")))

    def jittered(self, rng: np.random.Generator, shift_px: float, angle_rad: float, scale: float) -> CropGeometry:
        n = len(self.half)
        return CropGeometry(self.center + rng.normal(0, shift_px, (n, 2)), self.half * np.exp(rng.normal(0, scale, n)),
                            self.angle + rng.normal(0, angle_rad, n), self.view)


def crop_geometry(kin, q: np.ndarray, camera_poses: np.ndarray, config: GripNetConfig) -> CropGeometry:
    """Where the gripper of joint angles ``q`` (T, 7) lies in each frame of ``camera_poses`` (T, 12)."""
    from h2r_bench.calibration import camera_from_row

    focal = 0.5 * kin.height / np.tan(np.deg2rad(kin.fovy) / 2)
    center, half, angle, view = [], [], [], []
    for qt, cam in zip(q, camera_poses):
        kin.points(qt, OPENING_MAX)
        pos, mat = kin.grip()
        c = pos + mat[:, 2] * config.center_z
        uv = kin.project(np.stack([c, c + 0.01 * mat[:, 0], c + 0.01 * mat[:, 2]]), cam)
        ex, ez = uv[1] - uv[0], uv[2] - uv[0]
        cam_pos, cam_mat = camera_from_row(cam)
        depth = max(-float((c - cam_pos) @ cam_mat[:, 2]), 1e-3)
        ppm = focal / depth  # pixels per metre at the crop centre
        a = np.arctan2(ex[1], ex[0])
        if ez @ np.array([-np.sin(a), np.cos(a)]) < 0:  # keep the hand at the top of the crop
            a += np.pi
        center.append(uv[0])
        half.append(0.5 * config.extent * ppm)
        angle.append(a)
        lx, lz = np.linalg.norm(ex), np.linalg.norm(ez)
        view.append([lx / (0.01 * ppm), lz / (0.01 * ppm), (ex[0] * ez[1] - ex[1] * ez[0]) / max(lx * lz, 1e-9)])
    return CropGeometry(np.array(center), np.array(half), np.array(angle), np.array(view))


def crop(frames: torch.Tensor, geometry: CropGeometry, size: int) -> torch.Tensor:
    """Rotated square crops (T, 3, size, size) of full-size frames (T, 3, H, W) float, bilinear, zeros outside."""
    t, _, h, w = frames.shape
    cos, sin = np.cos(geometry.angle), np.sin(geometry.angle)
    # crop coordinates (a, b) in [-1, 1]^2 -> pixel centre + half * R(angle) (a, b) -> grid_sample's [-1, 1]
    theta = np.zeros((t, 2, 3))
    theta[:, 0, 0], theta[:, 0, 1] = geometry.half * cos * 2 / w, -geometry.half * sin * 2 / w
    theta[:, 1, 0], theta[:, 1, 1] = geometry.half * sin * 2 / h, geometry.half * cos * 2 / h
    theta[:, 0, 2] = 2 * geometry.center[:, 0] / w - 1
    theta[:, 1, 2] = 2 * geometry.center[:, 1] / h - 1
    grid = F.affine_grid(torch.as_tensor(theta, dtype=frames.dtype), [t, 3, size, size], align_corners=False)
    return F.grid_sample(frames, grid, mode="bilinear", padding_mode="zeros", align_corners=False)


class GripNet(nn.Module):
    """(crops (B, 3, S, S) in [0, 1], view (B, 3)) -> finger opening (B,) in metres, 0 .. ``OPENING_MAX``."""

    def __init__(self, config: GripNetConfig = GripNetConfig()):
        super().__init__()
        self.config = config
        layers, cin = [], 3
        for c in config.channels:  # each stage halves the crop
            layers += [nn.Conv2d(cin, c, 3, 1, 1, bias=False), nn.BatchNorm2d(c), nn.ReLU(inplace=True),
                       nn.Conv2d(c, c, 3, 2, 1, bias=False), nn.BatchNorm2d(c), nn.ReLU(inplace=True)]
            cin = c
        self.features = nn.Sequential(*layers)
        cells = (config.size // 2 ** len(config.channels)) ** 2
        self.head = nn.Sequential(nn.Linear(cin * cells + VIEW, config.hidden), nn.ReLU(inplace=True), nn.Linear(config.hidden, 1))

    def forward(self, crops: torch.Tensor, view: torch.Tensor) -> torch.Tensor:
        x = self.features(crops * 2 - 1).flatten(1)
        return OPENING_MAX * torch.sigmoid(self.head(torch.cat([x, view.to(x.dtype)], 1))[:, 0])


def read_openings(net: GripNet, frames: np.ndarray, geometry: CropGeometry, batch: int = 64) -> np.ndarray:
    """Openings (T,) m of full-size uint8 frames (T, H, W, 3) at the gripper placed by ``geometry``."""
    net.eval()
    out = []
    with torch.no_grad():
        for i in range(0, len(frames), batch):
            x = torch.from_numpy(np.array(frames[i : i + batch]))  # a copy: frames may be read-only
            x = x.float().div_(255).permute(0, 3, 1, 2)
            g = geometry[i : i + batch]
            out.append(net(crop(x, g, net.config.size), torch.as_tensor(g.view, dtype=torch.float32)))
    return torch.cat(out).numpy().astype(np.float64)
