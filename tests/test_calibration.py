"""The stored camera row (12 values a frame): one codec, its round trip, and a clear error for a wrong length."""

from __future__ import annotations

import numpy as np
import pytest

from h2r_bench.calibration import (
    CAMERA_ROW_SIZE,
    Calibration,
    camera_from_row,
    camera_to_row,
    sim_calibration,
)
from h2r_bench.errors import DatasetError


def _rotations(n: int, seed: int = 0) -> np.ndarray:
    q, _ = np.linalg.qr(np.random.default_rng(seed).normal(size=(n, 3, 3)))
    return q * np.sign(np.linalg.det(q))[:, None, None]  # proper rotations


def test_row_round_trip_one_frame_and_many():
    pos = np.random.default_rng(1).uniform(-1, 1, (5, 3))
    mat = _rotations(5)
    rows = camera_to_row(pos, mat)
    assert rows.shape == (5, CAMERA_ROW_SIZE)
    back_pos, back_mat = camera_from_row(rows)
    np.testing.assert_array_equal(back_pos, pos)
    np.testing.assert_array_equal(back_mat, mat)
    one_pos, one_mat = camera_from_row(rows[2])
    assert one_pos.shape == (3,) and one_mat.shape == (3, 3)
    np.testing.assert_array_equal(camera_to_row(one_pos, one_mat), rows[2])


def test_row_layout_is_position_then_row_major_matrix():
    """The layout the sim splits store: x, y, z, then m00 m01 m02 m10 ... m22 (envs.camera.CameraTrack.as_array)."""
    from h2r_bench.envs.camera import CameraTrack

    pos, mat = np.array([[1.0, 2.0, 3.0]]), np.arange(9.0).reshape(1, 3, 3)
    stored = CameraTrack(pos, mat, 48.0).as_array()
    assert stored.dtype == np.float32
    np.testing.assert_array_equal(stored, [[1, 2, 3, 0, 1, 2, 3, 4, 5, 6, 7, 8]])


def test_calibration_from_rows_to_rows_round_trip():
    rows = camera_to_row(np.random.default_rng(2).uniform(-1, 1, (4, 3)), _rotations(4, seed=3))
    calib = Calibration.from_rows(rows, 58.0)
    assert calib.width == 416 and calib.height == 224 and abs(calib.fovy_deg - 58.0) < 1e-9
    np.testing.assert_allclose(calib.to_rows(4), rows, atol=1e-12)


def test_sim_calibration_reads_the_rows_through_the_codec():
    rows = camera_to_row(np.zeros((3, 3)), _rotations(3, seed=4))
    calib = sim_calibration({"camera_fovy": 48.0, "hands": ["left"]}, rows)
    np.testing.assert_allclose(calib.to_rows(3), rows, atol=1e-12)
    assert set(calib.robot_bases) == {"left"} and calib.source == "sim recipe"


@pytest.mark.parametrize("bad", [np.zeros(11), np.zeros((4, 13)), np.float64(1.0)])
def test_a_row_of_the_wrong_length_is_one_clear_error(bad):
    with pytest.raises(DatasetError, match=r"expected 12 values per frame .* got shape"):
        camera_from_row(bad)


def test_pos_and_mat_of_different_shapes_are_refused():
    with pytest.raises(DatasetError, match="of one shape"):
        camera_to_row(np.zeros((2, 3)), np.zeros((3, 3, 3)))
