"""Trajectory consistency: DTW against a brute force over every warping path, nDTW and the per-clip numbers on
hand-made paths (the recorded path, a still one, a reversed one, a late one), and the open/closed agreement."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from h2r_bench.metrics.trajectory import CLOSE_BELOW, D_TH, dtw, ndtw, trajectory_metrics


def brute_force_dtw(a: np.ndarray, b: np.ndarray) -> float:
    """The least cost over every monotone path from (0, 0) to (n-1, m-1) with steps (1,0), (0,1), (1,1)."""
    n, m = len(a), len(b)
    best = np.inf

    def walk(i, j, cost):
        nonlocal best
        cost += np.linalg.norm(a[i] - b[j])
        if (i, j) == (n - 1, m - 1):
            best = min(best, cost)
            return
        for di, dj in ((1, 0), (0, 1), (1, 1)):
            if i + di < n and j + dj < m:
                walk(i + di, j + dj, cost)

    walk(0, 0, 0.0)
    return best


@pytest.mark.parametrize("n, m, seed", list(itertools.product((1, 3, 5), (2, 4), (0, 1))))
def test_dtw_equals_the_brute_force(n, m, seed):
    rng = np.random.default_rng(seed)
    a, b = rng.normal(size=(n, 3)), rng.normal(size=(m, 3))
    assert dtw(a, b) == pytest.approx(brute_force_dtw(a, b), rel=1e-12)


def path(t: int = 41) -> np.ndarray:
    """Reach forward 20 cm, lift 10 cm, carry sideways 15 cm (metres)."""
    s = np.linspace(0, 1, t)
    return np.stack([0.4 + 0.2 * np.minimum(s * 3, 1), 0.15 * np.clip(s * 3 - 2, 0, 1), 0.9 + 0.1 * np.clip(s * 3 - 1, 0, 1)], 1)


def test_ndtw_of_the_recorded_path_is_one_and_of_others_far_below():
    q = path()
    assert ndtw(q, q) == 1.0
    late = np.concatenate([q[:1].repeat(4, 0), q[:-4]])  # 4 frames late: DTW forgives most of it
    still = np.repeat(q[:1], len(q), 0)
    assert ndtw(late, q) > 0.7
    assert ndtw(still, q) < 0.05 and ndtw(q[::-1], q) < 0.05
    offset = q + np.array([D_TH, 0, 0])  # a constant 2 cm offset: exp(-1) along the diagonal, warping may do better
    assert np.exp(-1) <= ndtw(offset, q) < 0.9
    assert ndtw(still + [0, D_TH, 0], still) == pytest.approx(np.exp(-1), rel=1e-9)  # nothing to warp: exactly


def test_per_clip_numbers():
    q = path()
    open_ = np.full(len(q), 0.08)
    closed = open_.copy()
    closed[15:30] = 0.064  # closed on a cup
    found = np.ones(len(q), bool)
    same = trajectory_metrics(q, closed, found, q, closed)
    assert same == {"trajectory_error_cm": 0.0, "trajectory_similarity": 1.0, "gripper_agreement": 100.0,
                    "no_robot_frames": 0.0}
    lost = found.copy()
    lost[:5] = False
    shifted = trajectory_metrics(q + [0, 0, 0.01], open_, lost, q, closed)
    assert shifted["trajectory_error_cm"] == pytest.approx(1.0)
    # never closes: 15 frames wrong; and the 5 frames without a gripper agree with nothing
    assert shifted["gripper_agreement"] == pytest.approx(100 * (41 - 15 - 5) / 41)
    assert shifted["no_robot_frames"] == 5.0
    nothing = trajectory_metrics(q, open_, np.zeros(len(q), bool), q, open_)  # the right opening, but no gripper seen
    assert nothing["gripper_agreement"] == 0.0
    assert CLOSE_BELOW == 0.07
    with pytest.raises(ValueError, match="same number of frames"):
        trajectory_metrics(q[:-1], closed, found, q, closed)
