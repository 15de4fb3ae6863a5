"""Shared sim clips for the envs tests: rendered once per session (about 10-20 s each on 2 cores)."""

from __future__ import annotations

import pytest


@pytest.fixture(scope="session")
def fixed_clip():
    """Clip 0 of sim-h2r/tiny: pick-and-place, fixed camera."""
    from h2r_bench.envs import generate_clips

    return next(generate_clips("sim-h2r/tiny", 1))


@pytest.fixture(scope="session")
def ego_clip():
    """Clip 1 of sim-epic/tiny: grab the cup, egocentric camera."""
    from h2r_bench.envs import generate_clips

    return next(generate_clips("sim-epic/tiny", 1, start=1))
