"""Seeded percentile-bootstrap confidence intervals, resampling clips with replacement.

The leaderboard validator recomputes every interval from the per-clip rows with
:func:`bootstrap_ci`, so the procedure is pinned: ``numpy.random.Generator(PCG64(seed))`` draws a
``(num_samples, n)`` matrix of clip indices with ``integers(0, n)``; each row is one resample; the
interval is the ``alpha`` and ``1 - alpha`` quantiles, ``alpha = round((1 - level) / 2, 12)`` (numpy's
default ``linear`` method), of the resampled statistic. Same values, seed and numpy's PCG64 stream give the same
interval bit for bit.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

DEFAULT_NUM_SAMPLES = 1000
DEFAULT_LEVEL = 0.95


def bootstrap_indices(n: int, num_samples: int, seed: int) -> np.ndarray:
    """``(num_samples, n)`` int64 clip indices drawn with replacement from PCG64(seed)."""
    if n < 1:
        raise ValueError(f"bootstrap needs at least one clip, got n={n}")
    if num_samples < 1:
        raise ValueError(f"num_samples must be >= 1, got {num_samples}")
    rng = np.random.Generator(np.random.PCG64(seed))
    return rng.integers(0, n, size=(num_samples, n), dtype=np.int64)


def percentile_interval(statistics: np.ndarray, level: float = DEFAULT_LEVEL) -> tuple[float, float]:
    """Central ``level`` interval of bootstrap statistics (percentile method)."""
    if not 0.0 < level < 1.0:
        raise ValueError(f"level must lie in (0, 1), got {level}")
    alpha = round((1.0 - level) / 2.0, 12)  # 0.025 exactly for level 0.95, not 0.025000000000000022
    lo, hi = np.quantile(np.asarray(statistics, dtype=np.float64), [alpha, 1.0 - alpha])
    return float(lo), float(hi)


def bootstrap_ci(
    values: np.ndarray, *, num_samples: int = DEFAULT_NUM_SAMPLES, seed: int = 0, level: float = DEFAULT_LEVEL
) -> tuple[float, float]:
    """Percentile-bootstrap interval of the mean of per-clip ``values`` (1-D, finite)."""
    values = np.asarray(values, dtype=np.float64)
    if values.ndim != 1:
        raise ValueError(f"values must be 1-D (one value per clip), got shape {values.shape}")
    if not np.all(np.isfinite(values)):
        raise ValueError(f"values must be finite; {int(np.sum(~np.isfinite(values)))} of {len(values)} are not")
    indices = bootstrap_indices(len(values), num_samples, seed)
    return percentile_interval(values[indices].mean(axis=1), level)


def bootstrap_statistic_ci(
    n: int,
    statistic: Callable[[np.ndarray], float],
    *,
    num_samples: int = DEFAULT_NUM_SAMPLES,
    seed: int = 0,
    level: float = DEFAULT_LEVEL,
) -> tuple[float, float]:
    """Percentile-bootstrap interval of ``statistic(indices)`` over resamples of ``n`` clips.

    ``statistic`` receives one row of :func:`bootstrap_indices` (the same draws as
    :func:`bootstrap_ci` makes for the same ``n``, ``num_samples`` and ``seed``).
    """
    indices = bootstrap_indices(n, num_samples, seed)
    return percentile_interval(np.array([statistic(row) for row in indices], dtype=np.float64), level)
