"""Trajectory consistency: the gripper trajectory a video shows against the robot state the sim recorded.

On the sim splits the ground truth is exact: every clip stores the grip site's position and the
finger opening per frame (``extras/<clip_id>.npz``: ``eef_pose``, ``gripper``). The generated
video's trajectory is read by the shipped pose estimator (:mod:`h2r_bench.policy`); this module is
the comparison, numpy only. With ``p_t`` the read and ``q_t`` the recorded grip-site position (m),
``o_t`` / ``c_t`` the read / recorded opening, ``T`` = 41 frames:

* ``trajectory_error_cm`` = ``100 mean_t |p_t - q_t|``: frame by frame, **no temporal alignment**
  (the protocol's frames are time-aligned, and a controller following the video follows it in time).
* ``trajectory_similarity`` = nDTW (Ilharco et al. 2019, as EWMBench uses it) =
  ``exp(-DTW(p, q) / (T * D_TH))`` with ``D_TH`` = 2 cm: dynamic time warping with Euclidean
  step costs and steps (1, 0), (0, 1), (1, 1), so the path's *shape* counts and its timing is
  forgiven. On [0, 1]; 1 only for the recorded path itself.
* ``gripper_agreement`` = ``100 x`` the share of frames where a gripper is found **and** ``o_t < CLOSE_BELOW``
  equals ``c_t < CLOSE_BELOW`` (closed vs open, the estimator's own command threshold, 7 cm): a frame without a
  gripper agrees with nothing (pure noise used to agree 97.6% of the time, the estimator's guess on no gripper
  matching the recorded "open" of most frames).
* ``no_robot_frames``: frames where the estimator finds no gripper in the image (the grip-site heatmap's
  spread above ``FOUND_SPREAD_PX``). They are counted and kept in the position numbers above (whatever pose the
  estimator then reports), never dropped.

The same numbers on the reference video are the estimator's own error: the floor reported beside them.
"""

from __future__ import annotations

import numpy as np

D_TH = 0.02  # m: nDTW's distance scale
CLOSE_BELOW = 0.07  # m: the estimator's open/closed threshold (h2r_bench.policy.estimator.CLOSE_BELOW)
NAMES = ("trajectory_error_cm", "trajectory_similarity", "gripper_agreement", "no_robot_frames")


def dtw(a: np.ndarray, b: np.ndarray) -> float:
    """Dynamic time warping distance of two paths ``(Ta, D)``, ``(Tb, D)``: the least sum of Euclidean step costs."""
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    cost = np.linalg.norm(a[:, None] - b[None], axis=-1)
    acc = np.full((len(a) + 1, len(b) + 1), np.inf)
    acc[0, 0] = 0.0
    for i in range(1, len(a) + 1):
        row, prev = acc[i], acc[i - 1]
        for j in range(1, len(b) + 1):
            row[j] = cost[i - 1, j - 1] + min(prev[j], row[j - 1], prev[j - 1])
    return float(acc[-1, -1])


def ndtw(read: np.ndarray, recorded: np.ndarray, d_th: float = D_TH) -> float:
    """``exp(-DTW(read, recorded) / (len(recorded) * d_th))`` on [0, 1]."""
    return float(np.exp(-dtw(read, recorded) / (len(recorded) * d_th)))


def trajectory_metrics(read_pos: np.ndarray, read_opening: np.ndarray, found: np.ndarray,
                       recorded_pos: np.ndarray, recorded_opening: np.ndarray) -> dict[str, float]:
    """The four per-clip numbers of the module docstring; positions ``(T, 3)`` m, openings ``(T,)`` m, ``found`` ``(T,)`` bool."""
    read_pos, recorded_pos = np.asarray(read_pos, np.float64), np.asarray(recorded_pos, np.float64)
    t = len(recorded_pos)
    if read_pos.shape != (t, 3) or recorded_pos.shape != (t, 3) or len(read_opening) != t or len(found) != t \
            or len(recorded_opening) != t:
        raise ValueError(f"trajectories must have the same number of frames: read {read_pos.shape}, recorded "
                         f"{recorded_pos.shape}, openings {len(read_opening)} / {len(recorded_opening)}, found {len(found)}")
    closed_read = np.asarray(read_opening) < CLOSE_BELOW
    closed_rec = np.asarray(recorded_opening) < CLOSE_BELOW
    return {
        "trajectory_error_cm": float(100.0 * np.linalg.norm(read_pos - recorded_pos, axis=1).mean()),
        "trajectory_similarity": ndtw(read_pos, recorded_pos),
        "gripper_agreement": float(100.0 * np.mean((closed_read == closed_rec) & np.asarray(found, bool))),
        "no_robot_frames": float(np.sum(~np.asarray(found, bool))),
    }
