"""H2R-Kitchen-v0: Gymnasium's checker, the sim data's own rollout, determinism, registration, bad options."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")
import h2r_bench  # noqa: E402,F401  (registers the ids)
from h2r_bench.errors import EnvOptionError, H2RError  # noqa: E402
from h2r_bench.registration import ENVS  # noqa: E402

TINY = Path(h2r_bench.__file__).parent / "data" / "sim-h2r" / "tiny"


def _psnr(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    mse = ((a.astype(np.float64) - b.astype(np.float64)) / 255.0) ** 2
    return 10 * np.log10(1.0 / np.maximum(mse.reshape(len(a), -1).mean(1), 1e-10))


@pytest.mark.parametrize("env_id", sorted(ENVS))
def test_check_env_passes_without_warnings(env_id):
    from gymnasium.utils.env_checker import check_env

    env = gymnasium.make(env_id, render_mode="rgb_array")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
    env.close()
    ours = [w for w in caught if "robosuite" not in str(w.filename)]
    assert not ours, [str(w.message) for w in ours]


def _rollout(env, clip_id, actions):
    obs, info = env.reset(seed=0, options={"clip_id": clip_id})
    frames, rewards, infos = [obs["image"]], [], []
    for a in actions:
        obs, r, term, trunc, info = env.step(a)
        frames.append(obs["image"])
        rewards.append(r)
        infos.append(info)
    return np.stack(frames), rewards, infos, trunc, term


def test_recorded_actions_reproduce_the_robot_video_and_succeed():
    from h2r_bench.dataset.loader import PairedClipDataset
    from h2r_bench.envs.kitchen_env import normalize_action

    ds = PairedClipDataset(TINY, with_labels=True)
    clip = ds.clip("sim-h2r-tiny-000000")
    env = gymnasium.make("H2R-Kitchen-v0").unwrapped
    frames, rewards, infos, truncated, terminated = _rollout(env, clip.clip_id, normalize_action(clip.action[1:]))
    env.close()
    psnr = _psnr(frames, clip.robot)
    # frame 0 is the same state: its PSNR is the video codec's loss (AV1 of the stored split)
    assert psnr.min() > 27.0 and psnr.mean() > 30.0, psnr.round(1)
    assert infos[-1]["is_success"] and truncated and not terminated
    assert infos[-1]["progress"] == 100.0  # graded progress is exactly 100 where the success test passes
    assert not infos[0]["is_success"]  # the cube is not on the plate at the start
    assert infos[0]["progress"] == 0.0
    assert rewards[-1] == pytest.approx(1.0 - infos[-1]["tracking_error"])
    assert all(0 <= i["tracking_error"] < 0.05 for i in infos)


def test_a_rollout_without_images_has_the_same_physics():
    """reset(options={"render": False}) (what `h2r-bench execute` uses): no camera images, the same states and outcome."""
    from h2r_bench.dataset.loader import PairedClipDataset
    from h2r_bench.envs.kitchen_env import normalize_action

    clip = PairedClipDataset(TINY, with_labels=True).clip("sim-h2r-tiny-000001")
    actions = normalize_action(clip.action[1:])
    env = gymnasium.make("H2R-Kitchen-v0").unwrapped
    runs = []
    for render in (True, False):
        obs, _ = env.reset(seed=0, options={"clip_id": clip.clip_id, "render": render})
        steps = [env.step(a) for a in actions]
        runs.append((obs, steps))
    env.close()
    (_, drawn), (blank_obs, blank) = runs
    assert not blank_obs["image"].any() and not blank[-1][0]["image"].any()
    for (o1, r1, _, _, i1), (o2, r2, _, _, i2) in zip(drawn, blank, strict=True):
        np.testing.assert_array_equal(o1["state"], o2["state"])
        assert (i1["is_success"], i1["progress"]) == (i2["is_success"], i2["progress"])
        assert np.isnan(i2["tracking_error"]) and not np.isnan(i1["tracking_error"])
    assert blank[-1][3] and blank[-1][4]["is_success"] and blank[-1][1] == 1.0  # truncated, success bonus only
    with pytest.raises(EnvOptionError, match="render"):
        env.reset(options={"render": "no"})


def test_doing_nothing_fails_and_tracks_badly():
    from h2r_bench.dataset.loader import PairedClipDataset
    from h2r_bench.envs.kitchen_env import normalize_action

    clip = PairedClipDataset(TINY, with_labels=True).clip("sim-h2r-tiny-000000")
    env = gymnasium.make("H2R-Kitchen-v0").unwrapped
    still = np.repeat(normalize_action(clip.action[:1]), 40, 0)
    _, _, infos, _, _ = _rollout(env, clip.clip_id, still)
    env.close()
    assert not infos[-1]["is_success"]
    assert all(i["progress"] == 0.0 for i in infos)  # a robot that touches nothing makes no progress
    assert max(i["tracking_error"] for i in infos) > 0.01


def test_a_push_stopped_halfway_makes_partial_progress():
    """The recorded push of sim-h2r-tiny-000002 held still from frame 20 on (0.7 s of its 1.8 s push done): the box
    travels part of the required 9 cm, so progress is strictly between 0 and 100 and the success test fails."""
    from h2r_bench.dataset.loader import PairedClipDataset
    from h2r_bench.envs.kitchen_env import normalize_action

    clip = PairedClipDataset(TINY, with_labels=True).clip("sim-h2r-tiny-000002")
    assert clip.meta["task_name"] == "push_box"
    actions = normalize_action(clip.action[1:]).copy()
    actions[19:] = actions[18]
    env = gymnasium.make("H2R-Kitchen-v0").unwrapped
    _, _, infos, _, _ = _rollout(env, clip.clip_id, actions)
    env.close()
    assert not infos[-1]["is_success"]
    assert 5.0 < infos[-1]["progress"] < 95.0, infos[-1]["progress"]


def test_seeded_reset_and_steps_are_deterministic():
    env = gymnasium.make("H2R-Kitchen-v0").unwrapped
    env.action_space.seed(3)
    actions = [env.action_space.sample() for _ in range(3)]
    runs = []
    for _ in range(2):
        obs, info = env.reset(seed=7)
        seq = [obs]
        for a in actions:
            seq.append(env.step(a)[0])
        runs.append((info["clip_id"], seq))
    env.close()
    assert runs[0][0] == runs[1][0]
    for a, b in zip(runs[0][1], runs[1][1], strict=True):
        for key in a:
            np.testing.assert_array_equal(a[key], b[key])


def test_plan_option_and_observation_contract(tmp_path):
    from h2r_bench.video import write_video

    env = gymnasium.make("H2R-Kitchen-v0").unwrapped
    plan = np.full((41, 224, 416, 3), 7, np.uint8)
    plan[1] = 99
    obs, info = env.reset(options={"clip_id": "sim-h2r-tiny-000002", "plan": plan})
    assert info["clip_id"] == "sim-h2r-tiny-000002" and info["task"] == "push_box"
    assert (obs["plan"] == 99).all() and obs["step"] == 0 and obs["state"].shape == (8,)
    assert obs["state"][7] == pytest.approx(0.08, abs=1e-3)  # gripper open at the start
    path = write_video(tmp_path / "plan.mp4", plan, fps=8)
    obs2, _ = env.reset(options={"clip_id": "sim-h2r-tiny-000002", "plan": str(path)})
    assert np.abs(obs2["plan"].astype(int) - 99).max() <= 2
    np.testing.assert_array_equal(obs["image"], obs2["image"])
    env.close()


def test_bad_options_raise_project_errors(tmp_path):
    env = gymnasium.make("H2R-Kitchen-v0").unwrapped
    with pytest.raises(EnvOptionError, match="Did you mean sim-h2r-tiny-000001"):
        env.reset(options={"clip_id": "sim-h2r-tiny-00001"})
    with pytest.raises(EnvOptionError, match=r"\(41, 224, 416, 3\) uint8.*got shape \(40, 224, 416, 3\)"):
        env.reset(options={"clip_id": "sim-h2r-tiny-000000", "plan": np.zeros((40, 224, 416, 3), np.uint8)})
    with pytest.raises(EnvOptionError, match="no such video file"):
        env.reset(options={"plan": str(tmp_path / "missing.mp4")})
    with pytest.raises(EnvOptionError, match="unknown reset option"):
        env.reset(options={"clipid": "x"})
    not_sim = tmp_path / "real-split"
    shutil.copytree(TINY, not_sim)
    clips = not_sim / "h2r_bench" / "clips.jsonl"
    rows = [json.loads(line) for line in clips.read_text().splitlines()]
    for row in rows:
        row["meta"]["source"] = "h2r"
    clips.write_text("".join(json.dumps(r) + "\n" for r in rows))
    with pytest.raises(EnvOptionError, match="not a sim split"):
        env.reset(options={"split": str(not_sim)})
    with pytest.raises(H2RError, match="unknown split"):
        env.reset(options={"split": "sim-h2r/tinyy"})
    env.reset(seed=0)
    with pytest.raises(EnvOptionError, match="7 finite numbers"):
        env.step(np.full(7, np.nan))
    env.close()


def test_registration_is_lazy_and_both_ids_resolve():
    code = (
        "import sys, h2r_bench; assert 'gymnasium' not in sys.modules, 'import h2r_bench loaded gymnasium'\n"
        "import gymnasium; assert 'H2R-Kitchen-v0' in gymnasium.registry\n"
        "assert 'h2r_bench.envs.kitchen_env' not in sys.modules and 'mujoco' not in sys.modules\n"
        "print(gymnasium.spec('H2R-Kitchen-v0').entry_point)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "h2r_bench.envs.kitchen_env:H2RKitchenEnv"
    code = "import gymnasium; e = gymnasium.make('h2r_bench.envs:H2R-Kitchen-v0'); print(e.spec.id, e.spec.max_episode_steps)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["H2R-Kitchen-v0", "40"]


ASYNC = """
import numpy as np, gymnasium, h2r_bench
envs = gymnasium.make_vec("H2R-Kitchen-v0", num_envs=2, vectorization_mode="async")
obs, infos = envs.reset(seed=[0, 1])
assert obs["image"].shape == (2, 224, 416, 3), obs["image"].shape
obs, rewards, term, trunc, infos = envs.step(np.zeros((2, 7), np.float32))
assert rewards.shape == (2,) and obs["step"].tolist() == [1, 1]
envs.close()
print("ok")
"""


@pytest.mark.slow
def test_async_vector_env_steps():
    """The plain make_vec call, in a fresh process (as a user's script makes it)."""
    out = subprocess.run([sys.executable, "-c", ASYNC], capture_output=True, text=True, timeout=600)
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr[-2000:]


@pytest.mark.filterwarnings("ignore:This process .* is multi-threaded, use of fork:DeprecationWarning")
def test_forked_child_of_a_rendering_process_gets_a_clear_error():
    import os

    env = gymnasium.make("H2R-Kitchen-v0").unwrapped
    env.reset(seed=0)
    env.close()
    pid = os.fork()
    if pid == 0:  # child: a new env must refuse rather than hang
        code = 1
        try:
            gymnasium.make("H2R-Kitchen-v0").unwrapped.reset(seed=0)
        except EnvOptionError as err:
            code = 0 if "forkserver" in str(err) else 1
        finally:
            os._exit(code)
    _, status = os.waitpid(pid, 0)
    assert os.waitstatus_to_exitcode(status) == 0


def test_a_failed_reset_then_step_is_the_envs_own_error():
    """Through gymnasium.make's wrappers (issue 23): a clip id typo, then step, then bad actions and ids."""
    env = gymnasium.make("H2R-Kitchen-v0")
    with pytest.raises(EnvOptionError, match="no such clip.*Did you mean sim-h2r-tiny-000000"):  # issue 30
        env.reset(options={"clip_id": "sim-h2r-tiny-00000"})
    with pytest.raises(EnvOptionError, match="call reset"):
        env.step(np.zeros(7))
    with pytest.raises(EnvOptionError, match="clip id string"):
        env.reset(options={"clip_id": ["sim-h2r-tiny-000000"]})
    env.reset(seed=0, options={"clip_id": "sim-h2r-tiny-000000"})
    for bad in ("abc", {}, None, [1, 2], object()):
        with pytest.raises(EnvOptionError, match="7 finite numbers"):
            env.step(bad)
    obs, *_ = env.step(np.zeros(7))  # the episode goes on after the refusals
    assert obs["image"].shape == (224, 416, 3)
    env.close()


REPO = Path(__file__).resolve().parents[2]


def _doc_snippet() -> str:
    """docs/env.md's block with make_vec(forkserver) and RecordVideo."""
    import re

    blocks = re.findall(r"```python\n(.*?)```", (REPO / "docs" / "env.md").read_text(), flags=re.S)
    return next(b for b in blocks if "RecordVideo" in b)


def test_docs_show_make_vec_with_forkserver_and_record_video_and_the_setup_installs_moviepy():
    """issue 22: RecordVideo needs MoviePy (the env extra, which the Makefile installs); the docs show both calls."""
    snippet = _doc_snippet()
    assert 'vector_kwargs={"context": "forkserver"}' in snippet and "RecordVideo(" in snippet
    import tomllib

    extras = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["optional-dependencies"]
    assert any(dep.startswith("moviepy") for dep in extras["env"])
    install = next(line for line in (REPO / "Makefile").read_text().splitlines() if "pip install -e" in line)
    assert "env" in install.split("[", 1)[1].split("]", 1)[0].split(",")


def test_record_video_writes_an_episode(tmp_path):
    from gymnasium.wrappers import RecordVideo

    env = RecordVideo(gymnasium.make("H2R-Kitchen-v0", render_mode="rgb_array"), video_folder=str(tmp_path / "v"),
                      episode_trigger=lambda episode: True)
    env.reset(seed=0)
    for _ in range(3):
        env.step(np.zeros(7, np.float32))
    env.close()
    (video,) = (tmp_path / "v").glob("*.mp4")
    from h2r_bench.video import probe_video

    assert probe_video(video).num_frames >= 3


@pytest.mark.slow
def test_env_doc_snippet_runs(tmp_path):
    """The docs' make_vec(forkserver) + RecordVideo block as a user runs it: after this process has rendered."""
    code = "import gymnasium, h2r_bench\ngymnasium.make('H2R-Kitchen-v0').reset(seed=0)\n" + _doc_snippet()
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert out.returncode == 0, out.stderr[-2000:]
    assert list((tmp_path / "videos").glob("*.mp4"))
