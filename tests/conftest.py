"""Shared fixtures, the one home of each: synthetic sources (helpers in ``synthetic_sources.py``), the test cache,
and torch's thread count restored after every test.

Fixtures of one folder live in that folder's conftest.py (``envs/``: rendered sim clips; ``leaderboard/``,
``metrics/``, ``study/``), helpers that test modules import live in plain modules such as
``synthetic_sources.py``: a test module never imports ``conftest``.
"""

from __future__ import annotations

import os
import tempfile

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("HF_HUB_OFFLINE", "1")
# Built splits, feature caches and weights of the tests stay out of the user's ~/.cache.
os.environ["H2R_BENCH_CACHE"] = tempfile.mkdtemp(prefix="h2r-bench-tests-")
os.environ.pop("H2R_BENCH_DATA", None)
os.environ.pop("H2R_BENCH_WEIGHTS", None)
from h2r_bench.kernels import pin_cpu_kernels  # noqa: E402

pin_cpu_kernels()  # the kernels the command line runs (h2r_bench.kernels), so in-process numbers equal its numbers

from pathlib import Path  # noqa: E402

import pytest  # noqa: E402
from synthetic_sources import write_h2r_episode  # noqa: E402

@pytest.fixture
def h2r_source(tmp_path: Path) -> Path:
    """Six episodes in two categories: four one-clip episodes, one two-clip episode, one too short."""
    src = tmp_path / "H2R" / "data" / "v1"
    write_h2r_episode(src / "grab_cube" / "red_cube" / "episode_0.hdf5", jitter=0.004, seed=1)
    write_h2r_episode(src / "grab_cube" / "red_cube" / "episode_1.hdf5", seed=2)
    write_h2r_episode(src / "push_box" / "box" / "episode_0.hdf5", seed=3)
    write_h2r_episode(src / "push_box" / "box" / "episode_1.hdf5", seed=4)
    write_h2r_episode(src / "push_box" / "box" / "episode_2.hdf5", num_frames=330, seed=5)  # 11 s: two clips
    write_h2r_episode(src / "push_box" / "box" / "episode_3.hdf5", num_frames=60, seed=6)  # 2 s: too short
    return src


@pytest.fixture(autouse=True)
def _torch_threads_restored():
    """Put torch's intra-op thread count back after each test: an in-process ``main()`` (``train --threads N``)
    sets it, and a later test's float results must not depend on which tests ran before it in the worker."""
    import torch

    before = torch.get_num_threads()
    yield
    if torch.get_num_threads() != before:
        torch.set_num_threads(before)


def pytest_sessionfinish(session, exitstatus):
    import shutil

    shutil.rmtree(os.environ["H2R_BENCH_CACHE"], ignore_errors=True)
