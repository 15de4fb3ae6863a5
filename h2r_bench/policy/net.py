"""``PoseNet``: a small CNN that reads one robot frame and returns the grip-site pose and finger opening.

Convolutions at half resolution (112 x 208), a spatial soft-argmax over the last feature maps
(expected image coordinates of each channel, the keypoint layer of Levine et al.'s visuomotor
policies, precise below one feature cell) and a small MLP. Outputs, normalized by the training
statistics stored with the weights: grip-site position (3), ``cos 2 yaw``, ``sin 2 yaw`` (the yaw of a
parallel-jaw gripper is read modulo a half turn) and the finger opening.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import torch
from torch import nn
from torch.nn import functional as F


@dataclass(frozen=True)
class PoseNetConfig:
    height: int = 112
    width: int = 208
    channels: tuple[int, ...] = (24, 48, 64)
    keypoints: int = 32
    hidden: int = 256
    outputs: int = 6

    def to_dict(self) -> dict:
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}

    @classmethod
    def from_dict(cls, d: dict) -> PoseNetConfig:
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in d.items()})


def _block(cin: int, cout: int, stride: int) -> nn.Sequential:
    return nn.Sequential(nn.Conv2d(cin, cout, 3, stride, 1, bias=False), nn.BatchNorm2d(cout), nn.ReLU(inplace=True))


class PoseNet(nn.Module):
    def __init__(self, config: PoseNetConfig = PoseNetConfig()):
        super().__init__()
        self.config = config
        c = config.channels
        self.features = nn.Sequential(
            nn.Conv2d(5, c[0], 5, 2, 2, bias=False), nn.BatchNorm2d(c[0]), nn.ReLU(inplace=True),
            _block(c[0], c[1], 2), _block(c[1], c[2], 1),
            nn.Conv2d(c[2], config.keypoints, 1),
        )
        self.head = nn.Sequential(
            nn.Linear(3 * config.keypoints, config.hidden), nn.ReLU(inplace=True),
            nn.Linear(config.hidden, config.hidden), nn.ReLU(inplace=True),
            nn.Linear(config.hidden, config.outputs),
        )
        ys = torch.linspace(-1, 1, config.height).view(1, 1, -1, 1).expand(1, 1, config.height, config.width)
        xs = torch.linspace(-1, 1, config.width).view(1, 1, 1, -1).expand(1, 1, config.height, config.width)
        self.register_buffer("coords", torch.cat([xs, ys], 1), persistent=False)

    def forward(self, frames: torch.Tensor) -> torch.Tensor:
        """``frames`` (B, 3, H, W) float in [0, 1] at the config's size -> (B, outputs) normalized."""
        x = torch.cat([frames * 2 - 1, self.coords.expand(len(frames), -1, -1, -1)], 1)
        maps = self.features(x)
        b, k, h, w = maps.shape
        attn = F.softmax(maps.view(b, k, h * w), dim=-1)
        gy = torch.linspace(-1, 1, h, device=maps.device).repeat_interleave(w)
        gx = torch.linspace(-1, 1, w, device=maps.device).repeat(h)
        ex, ey = (attn * gx).sum(-1), (attn * gy).sum(-1)
        strength = maps.view(b, k, h * w).amax(-1)
        return self.head(torch.cat([ex, ey, torch.tanh(strength / 10)], 1))


def prepare(frames, config: PoseNetConfig) -> torch.Tensor:
    """(T, H, W, 3) uint8 frames (numpy or torch) -> (T, 3, h, w) float in [0, 1] at the net's size (area)."""
    x = torch.as_tensor(frames).permute(0, 3, 1, 2).float() / 255.0
    return F.interpolate(x, size=(config.height, config.width), mode="area")
