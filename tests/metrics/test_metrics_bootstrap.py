"""bootstrap_ci: pinned, deterministic, and in agreement with outside references."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from h2r_bench.metrics import METRICS
from h2r_bench.metrics.bootstrap import bootstrap_ci, bootstrap_indices, bootstrap_statistic_ci


def test_deterministic_and_seeded():
    values = np.random.default_rng(0).normal(size=50)
    assert bootstrap_ci(values) == bootstrap_ci(values.copy())
    assert bootstrap_ci(values, seed=1) != bootstrap_ci(values, seed=0)
    lo, hi = bootstrap_ci(values)
    assert lo < values.mean() < hi


def test_pinned_procedure():
    """The leaderboard validator recomputes intervals with this exact procedure (PCG64, row draws, linear quantiles)."""
    values = np.arange(10, dtype=np.float64) ** 2
    rng = np.random.Generator(np.random.PCG64(3))
    means = values[rng.integers(0, 10, size=(200, 10), dtype=np.int64)].mean(axis=1)
    expected = tuple(float(q) for q in np.quantile(means, [0.025, 0.975]))
    assert bootstrap_ci(values, num_samples=200, seed=3) == expected
    np.testing.assert_array_equal(bootstrap_indices(10, 200, 3), np.random.Generator(np.random.PCG64(3)).integers(
        0, 10, size=(200, 10), dtype=np.int64))


def test_agrees_with_scipy_and_the_normal_approximation():
    values = np.random.default_rng(1).normal(2.0, 3.0, size=400)
    lo, hi = bootstrap_ci(values, num_samples=4000)
    ref = stats.bootstrap((values,), np.mean, n_resamples=4000, method="percentile", random_state=0).confidence_interval
    half = 1.96 * values.std(ddof=1) / np.sqrt(len(values))
    assert lo == pytest.approx(ref.low, abs=0.1 * half) and hi == pytest.approx(ref.high, abs=0.1 * half)  # Monte Carlo
    assert lo == pytest.approx(values.mean() - half, abs=0.08 * half)
    assert hi == pytest.approx(values.mean() + half, abs=0.08 * half)


def test_level_and_degenerate_inputs():
    values = np.random.default_rng(2).uniform(size=30)
    narrow, wide = bootstrap_ci(values, level=0.5), bootstrap_ci(values, level=0.99)
    assert wide[0] < narrow[0] < narrow[1] < wide[1]
    assert bootstrap_ci(np.full(7, 0.25)) == (0.25, 0.25)
    assert bootstrap_ci(np.array([3.0])) == (3.0, 3.0)
    for bad, match in ((np.array([1.0, np.nan]), "finite"), (np.zeros((2, 2)), "1-D"), (np.array([]), "at least one")):
        with pytest.raises(ValueError, match=match):
            bootstrap_ci(bad)
    with pytest.raises(ValueError, match="level"):
        bootstrap_ci(values, level=1.0)


def test_statistic_ci_uses_the_same_draws():
    values = np.random.default_rng(3).normal(size=25)
    assert bootstrap_statistic_ci(25, lambda idx: values[idx].mean(), num_samples=300, seed=5) == pytest.approx(
        bootstrap_ci(values, num_samples=300, seed=5), rel=1e-12
    )


def test_registry_declares_every_metric_once():
    assert list(METRICS) == ["sr", "preference", "exec_sr", "exec_progress", "trajectory_error_cm",
                             "trajectory_similarity", "gripper_agreement", "no_robot_frames", "motion_similarity", "dynamic_degree", "fvd", "psnr",
                             "ssim", "mse", "embodiment", "arm_similarity", "clip_similarity", "dreamsim_similarity", "human_score"]
    lower_better = {name for name, m in METRICS.items() if not m.higher_is_better}
    assert lower_better == {"fvd", "mse", "trajectory_error_cm", "no_robot_frames"}
    assert [name for name, m in METRICS.items() if not m.per_clip] == ["sr", "preference", "fvd"]
    assert METRICS["psnr"].upper == 100.0 and METRICS["fvd"].to_dict()["range"] == [0.0, None]
