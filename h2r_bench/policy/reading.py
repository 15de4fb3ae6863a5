"""One read of a video's gripper trajectory, cached by content, so that evaluating and executing pay for it once.

Reading a 41-frame clip with the pose estimator costs about 2 s on this CPU, as much as the rest of
the evaluation. ``h2r-bench eval`` reads every generated clip (the trajectory metrics) and every
reference clip (their floor); ``h2r-bench execute`` / ``run --execute`` needs the same reads of the
generated clips. Both go through :func:`read_trajectory`, which keeps each read under
``<cache home>/trajectories/<estimator id>/<key>.npz`` (``allow_pickle=False``), where the key is the
sha256 of the decoded frames, the camera poses and the field of view, and the estimator id is the
sha256 of its weights file plus :data:`READ_VERSION` (bumped when the reading code changes). A read
is the same whichever command made it; an unreadable file is read again.
"""

from __future__ import annotations

import hashlib
import os
import warnings
from pathlib import Path

import numpy as np

from h2r_bench.policy.estimator import Trajectory

READ_VERSION = "read-v1"
_FIELDS = ("pos", "yaw", "quat", "opening", "found")


def default_cache_dir() -> Path:
    from h2r_bench.splits import cache_home

    return cache_home() / "trajectories"


def read_key(video: np.ndarray, camera_poses: np.ndarray, fovy: float | None) -> str:
    """sha256 of what a read depends on: the frames, the camera poses (float64) and the field of view."""
    digest = hashlib.sha256()
    digest.update(np.ascontiguousarray(video, dtype=np.uint8).tobytes())
    digest.update(str(np.asarray(video).shape).encode())
    digest.update(np.ascontiguousarray(camera_poses, dtype=np.float64).tobytes())
    digest.update(repr(None if fovy is None else float(fovy)).encode())
    return digest.hexdigest()


class TrajectoryCache:
    """Reads of one estimator, keyed by :func:`read_key`."""

    def __init__(self, root: str | Path, estimator):
        info = estimator.info()
        weights = (info.get("sha256") or "none").removeprefix("sha256:")[:16]
        self.dir = Path(root) / f"{READ_VERSION}-{weights}"

    def path(self, key: str) -> Path:
        return self.dir / f"{key}.npz"

    def get(self, key: str) -> Trajectory | None:
        path = self.path(key)
        if not path.is_file():
            return None
        try:
            with np.load(path, allow_pickle=False) as data:
                arrays = {k: data[k] for k in _FIELDS}
        except (OSError, ValueError, KeyError) as err:
            warnings.warn(f"{path}: unreadable cached trajectory ({err}); it will be read again", stacklevel=2)
            return None
        return Trajectory(arrays["pos"], arrays["yaw"], arrays["quat"], arrays["opening"], arrays["found"].astype(bool))

    def put(self, key: str, traj: Trajectory) -> None:
        self.dir.mkdir(parents=True, exist_ok=True)
        path = self.path(key)
        tmp = path.with_name(f".{path.stem}.tmp-{os.getpid()}-{id(traj)}.npz")
        try:
            np.savez(tmp, pos=traj.pos, yaw=traj.yaw, quat=traj.quat, opening=traj.opening, found=traj.shows_gripper)
            os.replace(tmp, path)
        finally:
            tmp.unlink(missing_ok=True)


def read_trajectory(estimator, video: np.ndarray, camera_poses: np.ndarray, fovy: float | None,
                    cache: TrajectoryCache | None = None) -> Trajectory:
    """``estimator.estimate(video, camera_poses, fovy)``, through ``cache`` when given (estimators without
    weights, such as the recorded-label stand-in, are never cached)."""
    camera_poses = np.asarray(camera_poses, dtype=np.float64)
    if cache is None or getattr(estimator, "path", None) is None:
        return estimator.estimate(video, camera_poses, fovy)
    key = read_key(video, camera_poses, fovy)
    traj = cache.get(key)
    if traj is None:
        traj = estimator.estimate(video, camera_poses, fovy)
        cache.put(key, traj)
    return traj
