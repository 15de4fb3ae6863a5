"""Synthetic paired clips of moving discs: smoke tests and benchmarks without rendering.

The "robot" clip of a pair shares the background and motion of the "human" clip but draws its
discs in other colours and sizes, so metrics separate copy-human from ground truth.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from h2r_bench.dataset.record import PairedClip
from h2r_bench.protocol import PROTOCOL, ClipSpec


def moving_shapes(seed: int, spec: ClipSpec = PROTOCOL, embodiment: int = 0) -> np.ndarray:
    """(T, H, W, 3) uint8: textured background and three discs on straight paths (from ``seed``)."""
    rng = np.random.default_rng(seed)
    t, h, w = spec.num_frames, spec.height, spec.width
    yy, xx = np.mgrid[:h, :w]
    background = (rng.integers(40, 200, (1, 1, 3)) + 25 * np.sin(xx / rng.uniform(8, 30))[..., None]).clip(0, 255)
    frames = np.broadcast_to(background.astype(np.uint8), (t, h, w, 3)).copy()
    shape_rng = np.random.default_rng(10_000 + embodiment)
    for _ in range(3):
        x0, y0 = rng.uniform(0.1 * w, 0.9 * w), rng.uniform(0.15 * h, 0.85 * h)
        vx, vy, r = rng.uniform(-4, 4), rng.uniform(-3, 3), rng.uniform(15, 40) * (1 + 0.3 * embodiment)
        color = shape_rng.integers(0, 256, 3)
        for k in range(t):
            frames[k][(xx - x0 - vx * k) ** 2 + (yy - y0 - vy * k) ** 2 < r * r] = color
    return frames


def synthetic_clips(num_clips: int, seed: int = 0, spec: ClipSpec = PROTOCOL) -> Iterator[PairedClip]:
    """``num_clips`` pairs: human = embodiment 0, robot = embodiment 1 of the same scene and motion."""
    for i in range(num_clips):
        yield PairedClip(
            clip_id=f"synthetic-{i:04d}",
            task="move the discs",
            human=moving_shapes(seed + i, spec, embodiment=0),
            robot=moving_shapes(seed + i, spec, embodiment=1),
            meta={"source": "synthetic", "seed": seed + i},
        )
