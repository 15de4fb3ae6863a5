"""Fixtures shared by the metric tests: one Kinetics I3D per session, synthetic clips."""

from __future__ import annotations

import numpy as np
import pytest


@pytest.fixture(scope="session")
def i3d_extractor():
    from h2r_bench.metrics.fvd import I3DFeatureExtractor

    return I3DFeatureExtractor()


def moving_disc_clip(num_frames: int = 9, height: int = 64, width: int = 64, seed: int = 0) -> np.ndarray:
    """uint8 (T, H, W, 3): a coloured disc moving over a gradient, different per seed."""
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:height, 0:width]
    colour = rng.integers(60, 256, size=3)
    x0, y0 = rng.uniform(0.2, 0.8) * width, rng.uniform(0.2, 0.8) * height
    vx, vy = rng.uniform(-2, 2, size=2)
    radius = rng.uniform(0.1, 0.25) * min(height, width)
    frames = np.empty((num_frames, height, width, 3), np.uint8)
    for t in range(num_frames):
        frame = np.stack([xx * 255 / width, yy * 255 / height, np.full_like(xx, 40.0)], -1)
        inside = (xx - x0 - vx * t) ** 2 + (yy - y0 - vy * t) ** 2 < radius**2
        frame[inside] = colour
        frames[t] = frame.astype(np.uint8)
    return frames


@pytest.fixture(scope="session")
def make_clip():
    """The :func:`moving_disc_clip` factory."""
    return moving_disc_clip
