"""``KeypointNet``: a small fully convolutional net that finds the Panda's keypoints in one robot frame.

It reads the frame at half resolution (112 x 208, plus two pixel-coordinate channels), works at 1/4 of
that with dilated residual blocks (a receptive field as wide as the frame), comes back to 1/2 with a
skip connection and writes one heatmap per keypoint (`h2r_bench.policy.kinematics.KEYPOINTS`). A
spatial softmax turns each heatmap into an expected position (soft-argmax, so positions are sub-pixel
and the loss is on pixels) and a spread; one more logit per keypoint says whether the point is inside
the frame at all (the shoulder often is not). Translation-equivariant, so the pixel error, not the
image position, is what is learned.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import NamedTuple

import torch
from torch import nn
from torch.nn import functional as F


class JsonConfig:
    """``to_dict`` / ``from_dict`` of a dataclass config stored as JSON in a weights file (tuples travel as lists)."""

    def to_dict(self) -> dict:
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}

    @classmethod
    def from_dict(cls, d: dict):
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in d.items()})


@dataclass(frozen=True)
class KeypointNetConfig(JsonConfig):
    height: int = 112  # input size (the frame is area-resized to it)
    width: int = 208
    full_height: int = 224  # the frame size the output pixels refer to
    full_width: int = 416
    stem: int = 32
    channels: int = 64
    dilations: tuple[int, ...] = (1, 2, 4, 8, 1, 2)
    keypoints: int = 12


class Keypoints(NamedTuple):
    uv: torch.Tensor  # (B, K, 2) expected pixel position (x, y) in the full-size frame
    spread: torch.Tensor  # (B, K) standard deviation of the heatmap, full-size pixels
    inside: torch.Tensor  # (B, K) logit: the keypoint is inside the frame
    log_heat: torch.Tensor  # (B, K, h, w) log-softmax over each heatmap


def _conv(cin: int, cout: int, stride: int = 1, dilation: int = 1, kernel: int = 3) -> nn.Sequential:
    pad = dilation * (kernel // 2)
    return nn.Sequential(nn.Conv2d(cin, cout, kernel, stride, pad, dilation, bias=False), nn.BatchNorm2d(cout),
                         nn.ReLU(inplace=True))


class _Residual(nn.Module):
    def __init__(self, c: int, dilation: int):
        super().__init__()
        self.a = _conv(c, c, dilation=dilation)
        self.b = nn.Sequential(nn.Conv2d(c, c, 3, 1, dilation, dilation, bias=False), nn.BatchNorm2d(c))

    def forward(self, x):
        return F.relu(x + self.b(self.a(x)))


class KeypointNet(nn.Module):
    def __init__(self, config: KeypointNetConfig = KeypointNetConfig()):
        super().__init__()
        self.config = config
        c = config
        self.stem = nn.Sequential(_conv(5, c.stem, stride=2, kernel=5), _conv(c.stem, c.stem))  # 1/2
        self.down = nn.Sequential(_conv(c.stem, c.channels, stride=2), *[_Residual(c.channels, d) for d in c.dilations])  # 1/4
        self.up = _conv(c.channels + c.stem, c.stem)
        self.heat = nn.Conv2d(c.stem, c.keypoints, 1)
        self.inside_scale = nn.Parameter(torch.ones(c.keypoints))
        self.inside_bias = nn.Parameter(torch.zeros(c.keypoints))
        ys = torch.linspace(-1, 1, c.height).view(1, 1, -1, 1).expand(1, 1, c.height, c.width)
        xs = torch.linspace(-1, 1, c.width).view(1, 1, 1, -1).expand(1, 1, c.height, c.width)
        self.register_buffer("coords", torch.cat([xs, ys], 1), persistent=False)

    def grid(self, h: int, w: int, device) -> tuple[torch.Tensor, torch.Tensor]:
        """Full-size pixel coordinates (pixel centres at +0.5, as `envs.camera.project`) of an (h, w) heatmap's cells."""
        c = self.config
        gx = (torch.arange(w, device=device, dtype=torch.float32) + 0.5) * (c.full_width / w)
        gy = (torch.arange(h, device=device, dtype=torch.float32) + 0.5) * (c.full_height / h)
        return gx, gy

    def forward(self, frames: torch.Tensor) -> Keypoints:
        """``frames`` (B, 3, H, W) float in [0, 1] at the config's size."""
        x = torch.cat([frames * 2 - 1, self.coords.expand(len(frames), -1, -1, -1)], 1)
        skip = self.stem(x)
        deep = self.down(skip)
        up = F.interpolate(deep, size=skip.shape[-2:], mode="bilinear", align_corners=False)
        logits = self.heat(self.up(torch.cat([up, skip], 1)))  # (B, K, h, w)
        b, k, h, w = logits.shape
        log_heat = F.log_softmax(logits.flatten(2), -1).view(b, k, h, w)
        p = log_heat.exp()
        gx, gy = self.grid(h, w, frames.device)
        px, py = p.sum(2), p.sum(3)  # marginals (B, K, w), (B, K, h)
        ux, uy = (px * gx).sum(-1), (py * gy).sum(-1)
        var = (px * gx**2).sum(-1) - ux**2 + (py * gy**2).sum(-1) - uy**2
        inside = self.inside_scale * logits.flatten(2).amax(-1) + self.inside_bias
        return Keypoints(torch.stack([ux, uy], -1), var.clamp_min(1e-6).sqrt(), inside, log_heat)


def prepare(frames, config: KeypointNetConfig) -> torch.Tensor:
    """(T, H, W, 3) uint8 frames (numpy or torch) -> (T, 3, h, w) float in [0, 1] at the net's size (area)."""
    x = torch.as_tensor(frames).float().div_(255.0).permute(0, 3, 1, 2)  # convert before the permute: 1.4x faster
    return F.interpolate(x, size=(config.height, config.width), mode="area")
