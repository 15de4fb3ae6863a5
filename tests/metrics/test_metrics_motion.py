"""Motion fidelity on hand-made clips: the reference scores 1, a still, reversed or shuffled copy scores far below,
a one-pixel shift barely moves it; the flow itself points where the pattern moves."""

from __future__ import annotations

import numpy as np
import pytest

from h2r_bench.metrics.motion import (CELL, SCALE, clip_flow, dynamic_degree, flow_shape, motion_metrics,
                                      motion_similarity)

T, H, W = 17, 224, 416


def textured(seed: int = 0) -> np.ndarray:
    """A smooth random texture (blurred noise), large enough to slide around."""
    import cv2

    rng = np.random.default_rng(seed)
    noise = rng.integers(0, 256, (H + 200, W + 200, 3), dtype=np.uint8)
    return cv2.GaussianBlur(noise, (0, 0), 3)


def moving_square_clip(seed: int = 0) -> np.ndarray:
    """A textured square that moves right, then down, over a still textured background."""
    background, square = textured(seed)[:H, :W], textured(seed + 1)[:80, :80]
    step = 6  # px per frame, about what the sim arm does
    xs = np.concatenate([40 + step * np.arange(11), np.full(6, 40 + 10 * step)])
    ys = np.concatenate([np.full(11, 40), 40 + step * np.arange(1, 7)])
    frames = np.repeat(background[None], T, axis=0).copy()
    for t, (x, y) in enumerate(zip(xs, ys)):
        frames[t, y : y + 80, x : x + 80] = square
    return frames


@pytest.fixture(scope="module")
def reference():
    clip = moving_square_clip()
    return clip, clip_flow(clip)


def scores(video: np.ndarray, ref_flow: np.ndarray) -> dict[str, float]:
    return motion_metrics(clip_flow(video), ref_flow)


def test_flow_shape_and_direction(reference):
    clip, flow = reference
    assert flow.shape == flow_shape(T, H, W) == (T - 1, H // SCALE // CELL, W // SCALE // CELL, 2) and flow.dtype == np.float32
    moving = np.linalg.norm(flow, axis=-1) > 0.5
    assert moving[:7].any() and not moving[:7, -3:, :].any()  # the square's cells move, the far corner does not
    dx, dy = flow[:7][moving[:7]].mean(axis=0)
    assert dx > 2 * abs(dy) and dx > 0.5  # first the square goes right (3 half-size px per frame)
    dx, dy = flow[11:][moving[11:]].mean(axis=0)
    assert dy > 2 * abs(dx)  # then down


def test_the_reference_itself_scores_one(reference):
    clip, flow = reference
    assert scores(clip, flow) == {"dynamic_degree": 1.0, "motion_similarity": 1.0}


def test_a_still_video_scores_zero(reference):
    clip, flow = reference
    still = np.repeat(clip[:1], T, axis=0)
    s = scores(still, flow)
    assert s["motion_similarity"] == 0.0 and s["dynamic_degree"] < 0.01


def test_reversed_and_shuffled_score_far_below(reference):
    clip, flow = reference
    reversed_ = scores(clip[::-1].copy(), flow)
    shuffled = scores(clip[np.random.default_rng(0).permutation(T)], flow)
    assert reversed_["motion_similarity"] < 0.3
    assert shuffled["motion_similarity"] < 0.4
    assert reversed_["dynamic_degree"] > 0.8  # as much motion, the wrong way: only motion similarity can tell


def test_a_one_pixel_shift_barely_moves_it(reference):
    clip, flow = reference
    shifted = np.roll(clip, 1, axis=2)
    assert scores(shifted, flow)["motion_similarity"] > 0.85


def test_too_much_motion_lowers_the_dynamic_degree(reference):
    clip, flow = reference
    jitter = clip.copy()
    jitter[1::2] = np.roll(clip[1::2], 6, axis=1)  # every other frame jumps 6 px
    assert dynamic_degree(clip_flow(jitter), flow) < 0.8


def test_the_camera_s_own_motion_earns_nothing():
    """On a moving camera every cell carries the camera's motion: a video that only moves as the camera does (no
    robot motion of its own) scores 0, however much of the reference's flow that shares; the robot's motion on top
    of the same camera motion scores 1."""
    from h2r_bench.metrics.motion import without_camera

    camera = np.zeros((3, 6, 8, 2), np.float32)
    camera[..., 0] = 1.5  # the head pans right: every cell moves 1.5 px a frame
    robot = np.zeros_like(camera)
    robot[:, 2:4, 3:5] = (0.0, 2.0)  # the arm moves down in four cells
    ref = camera + robot
    assert motion_similarity(camera, ref) == 0.0
    assert motion_similarity(ref, ref) == 1.0 and motion_similarity(robot, ref) == 1.0
    assert np.array_equal(without_camera(robot), robot)  # a still camera: the median cell is still, nothing changes
    raw = 1 - np.linalg.norm(camera - ref, axis=-1).sum() / (np.linalg.norm(camera, axis=-1).sum()
                                                             + np.linalg.norm(ref, axis=-1).sum())
    assert raw > 0.8  # what the uncompensated formula gave the camera's motion alone


def test_formulas_on_hand_made_flows():
    ref = np.zeros((2, 3, 4, 2), np.float32)
    ref[0, 1, 1] = (2.0, 0.0)
    gen = np.zeros_like(ref)
    gen[0, 1, 1] = (1.0, 0.0)  # half the motion, same direction: 1 - |1| / (1 + 2)
    assert motion_similarity(gen, ref) == pytest.approx(1 - 1 / 3)
    assert dynamic_degree(gen, ref) == pytest.approx((1 / 24 + 1e-3) / (2 / 24 + 1e-3))
    assert motion_similarity(-ref, ref) == 0.0  # opposite direction
    assert motion_similarity(np.zeros_like(ref), np.zeros_like(ref)) == 1.0  # nothing moves in either
    with pytest.raises(ValueError, match="same shape"):
        motion_similarity(ref[:1], ref)
    with pytest.raises(ValueError, match="one uint8 clip"):
        clip_flow(np.zeros((1, 8, 8, 3), np.uint8))
