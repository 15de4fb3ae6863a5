"""The evaluator's scorer of the ``trajectory`` group: read the gripper trajectory of a video, compare it with the
robot state the sim recorded (:mod:`h2r_bench.metrics.trajectory`).

Available on splits whose every clip is a sim clip with recorded ``eef_pose``, ``gripper`` and
``camera_poses`` and whose camera rig has a shipped estimator; elsewhere the metrics are n/a with
the reason. Each clip reads the generated video (its numbers) and the reference video (the floor:
the estimator's own error), both through the content-addressed cache of :mod:`h2r_bench.policy.reading`,
which ``h2r-bench execute`` reads too. One estimator per worker thread (the kinematic fit keeps state).
"""

from __future__ import annotations

import threading
from pathlib import Path

import numpy as np

from h2r_bench.metrics.trajectory import NAMES, trajectory_metrics

FLOOR = "floor:"  # prefix of the reference video's columns (the estimator's own error)


class TrajectoryScorer:
    group = "trajectory"

    def __init__(self, split, cache_dir: Path | None = None, estimator_path: Path | None = None):
        """``cache_dir``: where reads are kept (default ``<cache home>/trajectories``, shared with `execute`)."""
        from h2r_bench.policy.reading import default_cache_dir

        self.split = split
        self._estimator_path = estimator_path
        self._local = threading.local()
        self._rows = {}
        self._cache_root = Path(cache_dir) if cache_dir else default_cache_dir()
        self._reason = self._check()

    @classmethod
    def from_config(cls, split, config) -> TrajectoryScorer:
        return cls(split)

    @property
    def names(self) -> tuple[str, ...]:
        return (*NAMES, *(FLOOR + n for n in NAMES))

    def _check(self) -> str | None:
        from h2r_bench.dataset.layout import extras_path, load_clips

        rows = load_clips(self.split.root)
        cameras = {row.get("meta", {}).get("camera") for row in rows}
        if any(row.get("meta", {}).get("source") != "sim" for row in rows):
            return (f"trajectory metrics need recorded robot state: {self.split.name} is not a sim split "
                    "(sim-h2r/*, sim-epic/* have it)")
        if not all(extras_path(self.split.root, row["clip_id"]).is_file() for row in rows):
            return f"{self.split.name}: some clips have no extras (eef_pose, gripper, camera_poses); rebuild the split"
        if len(cameras) != 1:
            return f"{self.split.name}: clips of several camera rigs ({sorted(map(str, cameras))}); no single estimator"
        self.camera = cameras.pop()
        from h2r_bench.errors import H2RError
        from h2r_bench.policy.estimator import load_estimator

        try:
            self.info = load_estimator(self._estimator_path, camera=self.camera).info()
        except H2RError as err:
            return f"no pose estimator for the {self.camera} camera: {err}"
        self._rows = {row["clip_id"]: row for row in rows}
        return None

    def status(self) -> str | None:
        """None when available, else why the trajectory metrics are n/a on this split."""
        return self._reason

    def _estimator(self):
        if not hasattr(self._local, "estimator"):
            from h2r_bench.policy.estimator import load_estimator
            from h2r_bench.policy.reading import TrajectoryCache

            est = load_estimator(self._estimator_path, camera=self.camera)
            self._local.estimator = est
            self._local.cache = TrajectoryCache(self._cache_root, est)
        return self._local.estimator, self._local.cache

    def score(self, clip_id: str, pred: np.ndarray, ref: np.ndarray) -> dict[str, float]:
        """The four numbers for the generated clip and, under ``floor:`` names, for the reference clip."""
        from h2r_bench.dataset.layout import load_extras
        from h2r_bench.policy.reading import read_trajectory

        estimator, cache = self._estimator()
        labels = load_extras(self.split.root, clip_id, keys=("eef_pose", "gripper", "camera_poses"))
        fovy = self._rows[clip_id]["meta"].get("camera_fovy")
        recorded_pos, recorded_opening = labels["eef_pose"][:, :3], labels["gripper"]
        out = {}
        for prefix, video in (("", pred), (FLOOR, ref)):
            traj = read_trajectory(estimator, video, labels["camera_poses"], fovy, cache)
            values = trajectory_metrics(traj.pos, traj.opening, traj.shows_gripper, recorded_pos, recorded_opening)
            out.update({prefix + k: v for k, v in values.items()})
        return out
