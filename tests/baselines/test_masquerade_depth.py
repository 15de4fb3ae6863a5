"""Masquerade's depth stage: every step moves points along their lines of sight only (the pixels stay), smoothing
removes frame-to-frame depth noise, the floor and the anchor put a hand where a known surface says, and without a
surface neither runs (recorded)."""

from __future__ import annotations

import numpy as np
import pytest

from h2r_bench.baselines.masquerade import depth
from h2r_bench.baselines.masquerade.retarget import INDEX_TIP, THUMB_TIP, midpoints_and_apertures

CAM = np.array([0.0, -0.9, 1.5])  # a camera above and in front of a counter at z = 0.8
SURFACE = 0.8


def hand_path(t: int = 41, seed: int = 0) -> np.ndarray:
    """A hand that comes down to grasp at frame 20 (grip point 5 cm above the surface) and lifts; closes from 20."""
    rng = np.random.default_rng(seed)
    shape = rng.normal(scale=0.025, size=(21, 3))
    shape -= shape.mean(0)
    out = np.empty((t, 21, 3))
    for k in range(t):
        height = 0.05 + 0.15 * abs(k - 20) / 20
        pts = shape + np.array([0.1 + 0.004 * k, 0.0, SURFACE + height])
        mid = pts.mean(0)
        gap = 0.09 if k < 20 else 0.03
        pts[THUMB_TIP], pts[INDEX_TIP] = mid - [gap / 2, 0, 0], mid + [gap / 2, 0, 0]
        out[k] = pts
    return out


def pixels(kp3d, cam=CAM):
    rel = kp3d - cam
    return rel[..., :2] / np.linalg.norm(rel, axis=-1, keepdims=True)


def cams(t=41):
    return np.tile(CAM, (t, 1))


def test_each_step_moves_points_along_their_lines_of_sight():
    kp = hand_path()
    noisy = depth.along_sight(kp, cams(), np.random.default_rng(1).uniform(0.8, 1.2, len(kp)))
    prior = depth.DepthPrior(0.05, 0.0, 0.06, 0)
    for out in (depth.smooth_distance(noisy, cams()), depth.floor(noisy, cams(), SURFACE + 0.1)[0],
                depth.anchor(noisy, cams(), 20, SURFACE + 0.05)[0], depth.place_hand(noisy, cams(), 1.1, prior, SURFACE)[0]):
        np.testing.assert_allclose(pixels(out), pixels(kp), atol=1e-9)


def test_smoothing_removes_frame_to_frame_depth_noise():
    kp = hand_path()
    noisy = depth.along_sight(kp, cams(), np.exp(np.random.default_rng(2).normal(0, 0.12, len(kp))))
    before = np.linalg.norm(noisy - kp, axis=-1).mean()
    after = np.linalg.norm(depth.smooth_distance(noisy, cams()) - kp, axis=-1).mean()
    assert after < 0.5 * before


def test_unseen_frames_stay_unseen():
    kp = hand_path()
    kp[5:9] = np.nan
    out, record = depth.place_hand(kp, cams(), 1.0, depth.DepthPrior(0.05, 0.0, 0.06, 0), SURFACE)
    assert np.isnan(out[5:9]).all() and np.isfinite(out[:5]).all() and np.isfinite(out[9:]).all()


def test_floor_puts_the_lowest_keypoint_on_the_surface():
    kp = depth.along_sight(hand_path(), cams(), 1.4)  # pushed beyond: through the counter
    out, moved = depth.floor(kp, cams(), SURFACE)
    below = kp[..., 2].min(1) < SURFACE
    assert moved == below.sum() > 0
    np.testing.assert_allclose(out[below][..., 2].min(1), SURFACE, atol=1e-9)
    np.testing.assert_array_equal(out[~below], kp[~below])


def test_anchor_recovers_a_clip_wide_depth_bias():
    kp = hand_path()
    biased = depth.along_sight(kp, cams(), 0.85)  # PnP's short distance
    prior = depth.DepthPrior(grasp_height_m=0.05, floor_m=-0.5, close_below_m=0.06, shift_frames=0)
    assert depth.anchor_frame(biased, prior) is None or depth.anchor_frame(biased, prior) == 20
    out, record = depth.place_hand(biased, cams(), 1.0, prior, SURFACE, smooth_frames=1)
    assert record["anchor_frame"] == 20 and record["anchor_scale"] == pytest.approx(1 / 0.85, rel=1e-6)
    np.testing.assert_allclose(out, kp, atol=1e-9)
    mid, _ = midpoints_and_apertures(out)
    assert mid[20, 2] == pytest.approx(SURFACE + 0.05)
    assert "anchored at frame 20" in depth.describe(record)


def test_without_a_surface_only_scale_and_smoothing_run():
    kp = hand_path()
    out, record = depth.place_hand(kp, cams(), 1.2, depth.DepthPrior(0.05, 0.0, 0.06, 0), surface_z=None)
    assert record["anchor_frame"] is None and record["floored_frames"] == 0
    assert "no support surface" in depth.describe(record)
    np.testing.assert_allclose(depth.smooth_distance(depth.along_sight(kp, cams(), 1.2), cams()), out)


def test_prior_json_round_trip():
    prior = depth.DepthPrior(0.0421, -0.01, 0.055, -2)
    assert depth.DepthPrior.from_json(prior.to_json()) == prior
    assert depth.DepthPrior.from_json({**prior.to_json(), "grasp_height_m": None}).grasp_height_m is None
