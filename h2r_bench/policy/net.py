"""``PoseNet``: a small CNN that reads one robot frame and returns the grip-site pose and finger opening.

Four stride-2 convolutions at half resolution (112 x 208, with two pixel-coordinate channels), a
flattened 7 x 13 feature map (position stays explicit) and a two-layer MLP. Outputs, normalized by the training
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
    channels: tuple[int, ...] = (24, 48, 64, 64)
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
        layers = [nn.Conv2d(5, c[0], 5, 2, 2, bias=False), nn.BatchNorm2d(c[0]), nn.ReLU(inplace=True)]
        layers += [_block(a, b, 2) for a, b in zip(c, c[1:])]
        self.features = nn.Sequential(*layers)
        h, w = config.height, config.width
        for _ in c:
            h, w = (h + 1) // 2, (w + 1) // 2
        self.head = nn.Sequential(
            nn.Flatten(), nn.Linear(c[-1] * h * w, config.hidden), nn.ReLU(inplace=True),
            nn.Linear(config.hidden, config.outputs),
        )
        ys = torch.linspace(-1, 1, config.height).view(1, 1, -1, 1).expand(1, 1, config.height, config.width)
        xs = torch.linspace(-1, 1, config.width).view(1, 1, 1, -1).expand(1, 1, config.height, config.width)
        self.register_buffer("coords", torch.cat([xs, ys], 1), persistent=False)

    def forward(self, frames: torch.Tensor) -> torch.Tensor:
        """``frames`` (B, 3, H, W) float in [0, 1] at the config's size -> (B, outputs) normalized."""
        x = torch.cat([frames * 2 - 1, self.coords.expand(len(frames), -1, -1, -1)], 1)
        return self.head(self.features(x))


def prepare(frames, config: PoseNetConfig) -> torch.Tensor:
    """(T, H, W, 3) uint8 frames (numpy or torch) -> (T, 3, h, w) float in [0, 1] at the net's size (area)."""
    x = torch.as_tensor(frames).permute(0, 3, 1, 2).float() / 255.0
    return F.interpolate(x, size=(config.height, config.width), mode="area")
