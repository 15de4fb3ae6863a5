"""One rollout: a predicted video read by the pose estimator and followed by the Panda in ``H2R-Kitchen-v0``.

This module is all the code a rollout's row depends on beside the simulator (``h2r_bench.envs``) and the pose
estimator; the execution cache (``h2r_bench.policy.execute.ExecutionCache``) keys every row with the digest of
exactly these, so that changing how rows are counted (``execute``'s aggregation) reuses the rollouts already run.
"""

from __future__ import annotations

from typing import Any

import numpy as np


def make_env(split: str):
    """A fresh ``H2R-Kitchen-v0`` (the raw env: the runner does its own 40 steps)."""
    import gymnasium

    import h2r_bench  # noqa: F401  (registers the id)

    return gymnasium.make("H2R-Kitchen-v0", split=split).unwrapped


def follow(env, traj) -> list[tuple[dict, dict]]:
    """Step a reset env through a trajectory: step ``k`` targets frame ``k + 1``; (observation, info) per step."""
    from h2r_bench.envs.kitchen_env import normalize_action

    actions = normalize_action(traj.actions())
    out = []
    for k in range(1, len(actions)):
        obs, _, _, _, info = env.step(actions[k])
        out.append((obs, info))
    return out


def execute_clip(env, estimator, split: str, clip_id: str, video: np.ndarray, cache=None) -> dict[str, Any]:
    """Run one predicted video; returns its per-clip row. ``cache`` (`reading.TrajectoryCache`): the read that
    `h2r-bench eval` made of the same frames is reused."""
    from h2r_bench.policy.reading import read_trajectory

    # no camera images: the rollout's outcome needs only the physics (the plan is still the episode's plan)
    obs, info = env.reset(seed=0, options={"split": split, "clip_id": clip_id, "plan": video, "render": False})
    camera_poses, fovy = env.camera
    traj = read_trajectory(estimator, video, camera_poses, fovy, cache)
    steps = follow(env, traj)
    info = steps[-1][1]
    reached = np.stack([o["state"][:3].astype(np.float64) for o, _ in steps])
    lag = np.linalg.norm(reached - traj.pos[1:], axis=1)  # per step: where the Panda is, against where the video is
    return {"clip_id": clip_id, "task": info["task"], "success": bool(info["is_success"]),
            "progress": float(info["progress"]), "pose_error_m": float(lag.mean()),
            "lag_p90_m": float(np.percentile(lag, 90)), "accel_p90_m": path_acceleration(traj.pos)}


def path_acceleration(pos: np.ndarray) -> float:
    """The 90th percentile over frames of the read grip site's acceleration, |p[t+1] - 2 p[t] + p[t-1]| (m per
    frame squared): small for a robot's motion, large for a gripper that jumps back and forth."""
    pos = np.asarray(pos, dtype=np.float64)
    return float(np.percentile(np.linalg.norm(pos[2:] - 2 * pos[1:-1] + pos[:-2], axis=1), 90))
