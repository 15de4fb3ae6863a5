"""``H2R-Kitchen-v0``: the sim kitchen of a sim clip, where a robot video is executed by the Panda."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from h2r_bench.calibration import camera_from_row
from h2r_bench.errors import EnvOptionError
from h2r_bench.protocol import PROTOCOL

# Physical bounds of the dataset's action (grip-site target position in m, world frame; rotation
# vector in rad; gripper command), mapped affinely onto the env's [-1, 1] action box.
ACTION_LOW = np.array([-0.8, -0.6, 0.7, -np.pi, -np.pi, -np.pi, 0.0])
ACTION_HIGH = np.array([0.4, 0.6, 1.4, np.pi, np.pi, np.pi, 1.0])
STATE_LOW = np.array([-2.0, -2.0, -2.0, -1.0, -1.0, -1.0, -1.0, 0.0], dtype=np.float32)
STATE_HIGH = np.array([2.0, 2.0, 2.0, 1.0, 1.0, 1.0, 1.0, 0.1], dtype=np.float32)
DEFAULT_SPLIT = "sim-h2r/tiny"
_GL_PID: int | None = None  # the process whose EGL display the env's renderers use (a forked child cannot)


def normalize_action(action: np.ndarray) -> np.ndarray:
    """Dataset action(s) (..., 7) in physical units -> the env's [-1, 1] action."""
    a = (2.0 * (np.asarray(action, dtype=np.float64) - ACTION_LOW) / (ACTION_HIGH - ACTION_LOW)) - 1.0
    return np.clip(a, -1.0, 1.0).astype(np.float32)


def denormalize_action(action: np.ndarray) -> np.ndarray:
    """The env's [-1, 1] action(s) (..., 7) -> physical units (position m, rotation vector rad, gripper 0/1)."""
    a = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
    return ACTION_LOW + (a + 1.0) * 0.5 * (ACTION_HIGH - ACTION_LOW)


class H2RKitchenEnv(gym.Env):
    """
    ## Description

    The simulated kitchen of h2r-bench's sim splits (robosuite's Panda on a pedestal at a counter
    with a cube, a cup, a plate and a box; MuJoCo physics, the sim data's own controller), dressed
    exactly as one sim clip: its task, kitchen (layout and textures), lighting, object colours and
    start poses (all rebuilt from the clip's recorded recipe and seed) and its camera track (the
    clip's recorded ``camera_poses``). The robot starts where the clip's robot starts. A *plan* is a
    robot video of the clip (the reference, or a model's prediction); the agent is to make the
    rendered robot follow it and so solve the task. This closes the loop from a generated video to a
    physical rollout: `h2r-bench execute` turns a predicted video into actions with a pose
    estimator (`h2r_bench.envs.pose`) and reports the simulator's success rate.

    ## Action Space

    `Box(-1, 1, (7,), float32)`: the dataset's `action` convention, scaled affinely from
    `ACTION_LOW` / `ACTION_HIGH` onto [-1, 1] (`normalize_action` / `denormalize_action` convert):

    | index | physical quantity | physical range |
    |---|---|---|
    | 0-2 | grip-site target position (m, world frame) | x [-0.8, 0.4], y [-0.6, 0.6], z [0.7, 1.4] |
    | 3-5 | grip-site target orientation, rotation vector (axis x angle, world frame) | [-pi, pi] |
    | 6 | gripper command (> 0.5: close) | [0, 1] |

    During a step the target moves from the previous step's target to this one (linearly in
    position, slerp in orientation); the controller turns it into joint targets by damped
    least-squares IK every 6 physics steps and tracks them with computed torque at 480 Hz, exactly
    the controller that recorded the sim data (`h2r_bench.envs.robot`). One step is 1/8 s (one
    video frame, 60 physics steps).

    ## Observation Space

    `Dict`:

    | key | space | what |
    |---|---|---|
    | `image` | `Box(0, 255, (224, 416, 3), uint8)` | the robot camera's view now (the clip's camera at this frame) |
    | `plan` | `Box(0, 255, (224, 416, 3), uint8)` | the plan's next frame (the one this step should reach; the last frame once past the end) |
    | `state` | `Box((8,), float32)` | grip-site position (m), quaternion w, x, y, z, finger opening (m): the dataset's `observation.state` |
    | `step` | `Discrete(41)` | the frame index now (0 after reset) |

    ## Rewards

    Per step: `-tracking_error`, the mean absolute difference (RGB on [0, 1]) between the rendered
    frame the step reached and the plan's frame for that time (0 when the rendered robot is exactly
    where the plan shows it). At the last step `success_bonus` (default 1) is added when the
    simulator's success test holds. `info["tracking_error"]` and `info["is_success"]` carry both;
    `info["progress"]` (0-100) is the task's graded form of the same test (`h2r_bench.envs.tasks`:
    100 exactly when the test passes, 0 when nothing the task moves has moved), the `exec_progress`
    of `h2r-bench execute`.

    ## Starting State

    `reset(seed=..., options=...)` with `options` (all optional):

    * `split`: a sim split name or root (default: the env's `split` argument, `sim-h2r/tiny`);
    * `clip_id`: the clip to dress the scene as (default: drawn uniformly with the env's seeded
      `np_random`);
    * `plan`: an mp4 path or a `(41, 224, 416, 3)` uint8 array (default: the clip's reference
      robot video).
    * `render`: `False` for a rollout without camera images (about 40% of a step's time): `image`
      stays black, `info["tracking_error"]` is NaN and the reward is the success bonus alone; the
      physics, `state`, `is_success` and `progress` are the same (`h2r-bench execute` uses it).

    The robot is at the clip's start (the Panda's rest posture, gripper open), objects at the
    clip's start poses, at rest. Everything is deterministic: the same seed and options give the
    same observations, and the same actions the same rollout.

    ## Episode End

    The episode is truncated after 40 steps (the plan's 41 frames span 5 s); it never terminates
    early. `info["is_success"]` at the last step is the simulator's success test of the task (the
    same test that labels the sim data), evaluated on the start and the current object poses.

    ## Arguments

    ```python
    import gymnasium, h2r_bench
    env = gymnasium.make("H2R-Kitchen-v0", split="sim-h2r/tiny", render_mode="rgb_array", success_bonus=1.0)
    obs, info = env.reset(seed=0, options={"clip_id": "sim-h2r-tiny-000000"})
    ```

    * `split`: the default sim split that clips are drawn from.
    * `render_mode`: `None` or `"rgb_array"` (`render()` returns the robot camera's current view).
    * `success_bonus`: reward added at the last step on success.

    `gymnasium.make_vec("H2R-Kitchen-v0", num_envs=N, vectorization_mode="async")` runs N envs in
    subprocesses. A process that has already rendered an H2R env cannot fork working children (EGL
    state does not survive a fork): there, pass `vector_kwargs={"context": "forkserver"}`; the env
    raises `EnvOptionError` saying so instead of hanging.

    ## Version History

    * v0: initial version (h2r-bench 0.1); `info["progress"]` and the `render` reset option added since (no change to
      observations, actions or rewards of a rendered episode).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": PROTOCOL.fps}

    def __init__(self, split: str = DEFAULT_SPLIT, render_mode: str | None = None, success_bonus: float = 1.0):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise EnvOptionError(f"render_mode must be one of {self.metadata['render_modes']} or None, got {render_mode!r}")
        self.render_mode = render_mode
        self.success_bonus = float(success_bonus)
        self.default_split = split
        self.num_steps = PROTOCOL.num_frames - 1
        frame = spaces.Box(0, 255, PROTOCOL.frame_shape, np.uint8)
        self.observation_space = spaces.Dict(
            {"image": frame, "plan": frame, "state": spaces.Box(STATE_LOW, STATE_HIGH, (8,), np.float32),
             "step": spaces.Discrete(PROTOCOL.num_frames)}
        )
        self.action_space = spaces.Box(-1.0, 1.0, (7,), np.float32)
        self._world = None
        self._renderer = None
        self._splits: dict[str, Any] = {}
        self._clip: dict[str, Any] | None = None
        self._image: np.ndarray | None = None

    # --- sim world (one per env instance, so several envs in a process do not share a scene) ---

    def _sim(self):
        global _GL_PID
        if self._world is None:
            from h2r_bench.envs.render import PairRenderer
            from h2r_bench.envs.scene import World

            if _GL_PID is not None and _GL_PID != os.getpid():
                raise EnvOptionError(
                    "this process was forked from one that had already rendered with EGL, whose state a child "
                    "cannot use (it would hang); create the vector env with "
                    "gymnasium.make_vec(..., vectorization_mode='async', vector_kwargs={'context': 'forkserver'}) "
                    "or make it before any H2R env renders")
            self._world = World()
            self._renderer = PairRenderer(self._world)
            _GL_PID = os.getpid()
        return self._world, self._renderer

    def _split(self, name: str):
        if name not in self._splits:
            from h2r_bench.dataset.layout import load_clips
            from h2r_bench.splits import resolve_split

            split = resolve_split(name)
            rows = {row["clip_id"]: row for row in load_clips(split.root)}
            if not rows or any(row.get("meta", {}).get("source") != "sim" for row in rows.values()):
                raise EnvOptionError(f"options['split']={name!r}: not a sim split (its clips have no sim recipe); "
                                     "H2R-Kitchen-v0 dresses sim clips only: use sim-h2r/* or sim-epic/*")
            self._splits[name] = (split, rows)
        return self._splits[name]

    # --- Gymnasium API ---

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = set(options) - {"split", "clip_id", "plan", "render"}
        if unknown:
            raise EnvOptionError(f"unknown reset option(s) {sorted(unknown)}; known: split, clip_id, plan, render")
        if not isinstance(options.get("render", True), bool):
            raise EnvOptionError(f"options['render'] must be True or False, got {options['render']!r}")
        self._clip = None  # a reset that fails leaves no episode to step (step says: call reset())
        split, rows = self._split(str(options.get("split", self.default_split)))
        clip_id = options.get("clip_id")
        if clip_id is None:
            ids = sorted(rows)
            clip_id = ids[int(self.np_random.integers(len(ids)))]
        if not isinstance(clip_id, str):
            raise EnvOptionError(f"options['clip_id'] must be a clip id string, got {type(clip_id).__name__} "
                                 f"{str(clip_id)[:60]!r}")
        if clip_id not in rows:
            from h2r_bench.text import near_names

            near = near_names(clip_id, sorted(rows))
            hint = f" Did you mean {', '.join(near)}?" if near else ""
            raise EnvOptionError(f"options['clip_id']={clip_id!r}: no such clip in {split.name} ({len(rows)} clips).{hint}")
        plan = self._plan(options.get("plan"), split, clip_id)
        self._dress(split, rows[clip_id])
        self._clip["plan"] = plan
        self._clip["render"] = options.get("render", True)
        self._image = self._render_frame(0)
        if self._image is None:
            self._image = np.zeros(PROTOCOL.frame_shape, np.uint8)
        return self._obs(), self._info(tracking_error=0.0 if self._clip["render"] else float("nan"))

    def step(self, action):
        if self._clip is None:
            raise EnvOptionError("call reset() before step()")
        if self._k >= self.num_steps:
            raise EnvOptionError(f"the episode ended after {self.num_steps} steps; call reset()")
        try:
            action = np.asarray(action, dtype=np.float64).reshape(-1)
        except (TypeError, ValueError):
            action = None
        if action is None or action.shape != (7,) or not np.all(np.isfinite(action)):
            raise EnvOptionError(f"action must be 7 finite numbers in [-1, 1], got {str(action)[:80]!r}")
        target = denormalize_action(action)
        self._advance(target)
        self._k += 1
        tracking = float("nan")
        image = self._render_frame(self._k)
        if image is not None:
            self._image = image
            plan_frame = self._clip["plan"][self._k]
            tracking = float(np.abs(self._image.astype(np.float32) - plan_frame.astype(np.float32)).mean() / 255.0)
        truncated = self._k >= self.num_steps
        info = self._info(tracking_error=tracking)
        reward = (0.0 if np.isnan(tracking) else -tracking) + (self.success_bonus if truncated and info["is_success"] else 0.0)
        return self._obs(), float(reward), False, truncated, info

    @property
    def camera(self) -> tuple[np.ndarray, float]:
        """The dressed clip's camera: poses (41, 12: position, row-major MuJoCo camera frame) and fovy (degrees)."""
        if self._clip is None:
            raise EnvOptionError("call reset() before reading the camera")
        return self._clip["cameras"].copy(), self._clip["fovy"]

    def render(self):
        if self.render_mode == "rgb_array" and self._image is not None:
            return self._image.copy()
        return None

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
        self._renderer = None
        self._world = None

    # --- helpers ---

    def _plan(self, plan, split, clip_id: str) -> np.ndarray:
        shape = PROTOCOL.clip_shape
        if plan is None:
            from h2r_bench.dataset.loader import PairedClipDataset

            dataset = PairedClipDataset(split.root)
            try:
                return dataset.video(clip_id)
            finally:
                dataset.close()
        if isinstance(plan, (str, Path)):
            from h2r_bench.errors import VideoError
            from h2r_bench.video import read_video

            path = Path(plan)
            if not path.is_file():
                raise EnvOptionError(f"options['plan']={str(plan)!r}: no such video file")
            try:  # a plan is one protocol clip: a file that would decode to more is refused before decoding
                plan = read_video(path, max_bytes=int(np.prod(shape)))[0]
            except VideoError as err:
                raise EnvOptionError(f"options['plan'] ({path}): {err.reason}") from None
            where = f"options['plan'] ({path})"
        else:
            where = "options['plan']"
        plan = np.asarray(plan)
        if plan.shape != shape or plan.dtype != np.uint8:
            raise EnvOptionError(f"{where}: a plan is a {shape} uint8 robot video, got shape {plan.shape} dtype {plan.dtype}")
        return np.ascontiguousarray(plan)

    def _dress(self, split, row: dict[str, Any]) -> None:
        from h2r_bench.dataset.layout import load_extras
        from h2r_bench.envs.paired import ClipRecipe, dress
        from h2r_bench.envs.robot import GRIPPER_OPEN

        world, _ = self._sim()
        meta = row["meta"]
        recipe = ClipRecipe(meta["task_name"], meta["kitchen_id"], meta["lighting_id"], meta["camera"], int(meta["seed"]))
        cameras = load_extras(split.root, row["clip_id"], keys=("camera_poses",)).get("camera_poses")
        if cameras is None:
            raise EnvOptionError(f"{split.root}: clip {row['clip_id']} has no camera_poses extra; rebuild the split")
        _, start, _ = dress(recipe, world)
        rig, d = world.panda, world.data
        pos, mat = rig.eef(d)
        self._q_des = rig.ik(d.qpos[rig.qpos].copy(), pos, mat, iterations=30)
        self._qd_des = np.zeros(7)
        self._target = (pos.copy(), _quat(mat), False)
        self._opening = GRIPPER_OPEN
        self._first = True
        self._k = 0
        self._clip = {"split": split.name, "clip_id": row["clip_id"], "recipe": recipe, "start": start,
                      "cameras": cameras.astype(np.float64), "fovy": float(meta["camera_fovy"])}

    def _advance(self, target: np.ndarray) -> None:
        """60 physics steps toward ``target`` (physical units), as ``robot.run_plan`` does between frames."""
        from h2r_bench.envs.geometry import mat_from_quat, slerp
        from h2r_bench.envs.robot import GRIPPER_CLOSED, GRIPPER_OPEN, IK_EVERY

        world, _ = self._sim()
        mj, m, d, rig = world.mj, world.model, world.data, world.panda
        steps = round(1.0 / (PROTOCOL.fps * m.opt.timestep))
        pos0, quat0, _ = self._target
        pos1, quat1, closed = target[:3], _quat_from_rotvec(target[3:6]), bool(target[6] > 0.5)
        dt = m.opt.timestep
        for s in range(steps):
            if s % IK_EVERY == 0:
                u = s / steps
                pos = (1 - u) * pos0 + u * pos1
                q_new = rig.ik(self._q_des, pos, mat_from_quat(slerp(quat0, quat1, u)))
                self._qd_des = np.zeros(7) if self._first else (q_new - self._q_des) / (IK_EVERY * dt)
                self._first = False
                self._q_des = q_new
                opening = self._opening if s == 0 else (GRIPPER_CLOSED if closed else GRIPPER_OPEN)
                d.ctrl[rig.finger_act] = (opening, -opening)
            d.ctrl[rig.arm_act] = rig.torque(d, self._q_des, self._qd_des)
            mj.mj_step(m, d)
        self._opening = GRIPPER_CLOSED if closed else GRIPPER_OPEN
        self._target = (np.asarray(pos1, dtype=np.float64), quat1, closed)

    def _render_frame(self, k: int) -> np.ndarray | None:
        """Frame ``k``'s camera view (None without images). The kinematics are brought up to date either way: the
        controller reads them, so a rollout without images is the same rollout."""
        world, renderer = self._sim()
        mj = world.mj
        cam = self._clip["cameras"][k]
        renderer.set_camera(world, *camera_from_row(cam), self._clip["fovy"])
        mj.mj_kinematics(world.model, world.data)
        mj.mj_camlight(world.model, world.data)
        if not self._clip["render"]:
            return None
        return renderer.render(world, "robot", with_mask=False)[0]

    def _state(self) -> np.ndarray:
        world, _ = self._sim()
        rig, d = world.panda, world.data
        pos, mat = rig.eef(d)
        opening = d.qpos[rig.finger_qpos[0]] - d.qpos[rig.finger_qpos[1]]
        state = np.concatenate([pos, _quat(mat), [opening]]).astype(np.float32)
        return np.clip(state, STATE_LOW, STATE_HIGH)

    def _outcome(self) -> tuple[bool, float]:
        """(the task's success test, its graded progress on [0, 100]) on the start and the current object poses;
        a simulation that blew up (non-finite state) neither succeeds nor progresses."""
        from h2r_bench.envs.scene import OBJECTS
        from h2r_bench.envs.tasks import TASKS

        world, _ = self._sim()
        if not np.all(np.isfinite(world.data.qpos)):
            return False, 0.0
        now = {n: world.object_pose(n) for n in OBJECTS}
        task, start = TASKS[self._clip["recipe"].task], self._clip["start"]
        progress = task.graded(start, now)
        return progress == 100.0, progress

    def _obs(self) -> dict[str, Any]:
        plan = self._clip["plan"]
        return {"image": self._image.copy(), "plan": plan[min(self._k + 1, len(plan) - 1)].copy(),
                "state": self._state(), "step": int(self._k)}

    def _info(self, tracking_error: float) -> dict[str, Any]:
        success, progress = self._outcome()
        return {"clip_id": self._clip["clip_id"], "split": self._clip["split"], "task": self._clip["recipe"].task,
                "tracking_error": float(tracking_error), "is_success": success, "progress": progress}


def _quat(mat: np.ndarray) -> np.ndarray:
    from h2r_bench.envs.geometry import quat_from_mat

    return quat_from_mat(mat)


def _quat_from_rotvec(rotvec: np.ndarray) -> np.ndarray:
    angle = float(np.linalg.norm(rotvec))
    if angle < 1e-12:
        return np.array([1.0, 0.0, 0.0, 0.0])
    axis = np.asarray(rotvec, dtype=np.float64) / angle
    return np.concatenate([[np.cos(angle / 2)], np.sin(angle / 2) * axis])
