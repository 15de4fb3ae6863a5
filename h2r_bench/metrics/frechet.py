"""The Fréchet distance and FVD's bias-shifted bootstrap interval on feature arrays: numpy and scipy, no torch.

The recipe (N - 1 covariances, ``sqrtm`` real part, the nuclear-norm form for resamples, the bias
shift) is documented in :mod:`h2r_bench.metrics.fvd`, which re-exports everything here. This part is
apart so that ``leaderboard validate``, which recomputes FVD from a submission's features, never
imports torch (a few hundred MB of memory for a JSON check).
"""

from __future__ import annotations

import warnings
from dataclasses import asdict, dataclass

import numpy as np

from h2r_bench.errors import RankDeficientCovarianceWarning
from h2r_bench.metrics.bootstrap import bootstrap_indices, percentile_interval
from h2r_bench.metrics.feature_cache import I3D_FEATURE_VERSION

COVARIANCE = "unbiased sample covariance (N - 1)"
DEFAULT_FVD_BOOTSTRAP = 200
FEATURE_VERSION = I3D_FEATURE_VERSION


def _check_features(feats: np.ndarray, name: str) -> np.ndarray:
    feats = np.asarray(feats, dtype=np.float64)
    if feats.ndim != 2 or feats.shape[0] < 2:
        raise ValueError(f"{name} must be (N, D) with N >= 2 clips, got shape {feats.shape}")
    if not np.all(np.isfinite(feats)):
        raise ValueError(f"{name} holds non-finite features")
    return feats


def _frechet(a: np.ndarray, b: np.ndarray) -> float:
    """Fréchet distance of two validated float64 feature sets (N - 1 covariances, sqrtm real part)."""
    import scipy.linalg  # here, not at import: start-up of `h2r-bench eval` stays short

    mu_a, mu_b = a.mean(axis=0), b.mean(axis=0)
    cov_a, cov_b = np.cov(a, rowvar=False, ddof=1), np.cov(b, rowvar=False, ddof=1)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # sqrtm's "singular matrix" warning: expected when N <= D
        covmean = scipy.linalg.sqrtm(cov_a @ cov_b)
        if not np.all(np.isfinite(covmean)):  # as pytorch-fid: nudge the diagonal and retry
            offset = np.eye(len(cov_a)) * 1e-6
            covmean = scipy.linalg.sqrtm((cov_a + offset) @ (cov_b + offset))
    diff = mu_a - mu_b
    value = diff @ diff + np.trace(cov_a) + np.trace(cov_b) - 2.0 * np.trace(np.real(covmean))
    return max(float(value), 0.0)


def _frechet_nuclear(a: np.ndarray, b: np.ndarray) -> float:
    """`_frechet` through the nuclear-norm identity of the module docstring (exact; no D x D sqrtm)."""
    mu_a, mu_b = a.mean(axis=0), b.mean(axis=0)
    xa, xb = a - mu_a, b - mu_b
    na, nb = len(a) - 1, len(b) - 1
    cross = np.linalg.svd(xa @ xb.T, compute_uv=False).sum() / np.sqrt(na * nb)
    diff = mu_a - mu_b
    value = diff @ diff + np.einsum("ij,ij->", xa, xa) / na + np.einsum("ij,ij->", xb, xb) / nb - 2.0 * cross
    return max(float(value), 0.0)


def _warn_if_rank_deficient(n: int, dim: int, name: str) -> bool:
    if n <= dim:
        warnings.warn(
            f"FVD: {n} {name} clips for {dim}-d features: the covariance has rank <= {n - 1} < {dim}; "
            "FVD is biased upward and comparable only at equal clip counts",
            RankDeficientCovarianceWarning,
            stacklevel=3,
        )
        return True
    return False


def frechet_distance(feats_a: np.ndarray, feats_b: np.ndarray) -> float:
    """Fréchet distance between two feature sets ``(N_a, D)``, ``(N_b, D)`` (float64, N - 1 covariance)."""
    a, b = _check_features(feats_a, "feats_a"), _check_features(feats_b, "feats_b")
    if a.shape[1] != b.shape[1]:
        raise ValueError(f"feature dimensions differ: {a.shape[1]} vs {b.shape[1]}")
    _warn_if_rank_deficient(len(a), a.shape[1], "first-set")
    _warn_if_rank_deficient(len(b), b.shape[1], "second-set")
    return _frechet(a, b)


@dataclass(frozen=True)
class FVDReport:
    """An FVD value with what it depends on: clip counts, covariance, bootstrap interval."""

    value: float
    num_real: int
    num_fake: int
    feature_dim: int
    covariance: str
    rank_deficient: bool
    ci_low: float | None
    ci_high: float | None
    ci_level: float
    bootstrap_mean: float | None  # above `value` when resampling's duplicate clips inflate FVD (see module doc)
    bootstrap_samples: int
    bootstrap_seed: int
    paired: bool
    features: str = FEATURE_VERSION

    def to_dict(self) -> dict:
        return asdict(self)


def fvd_report(
    real_features: np.ndarray,
    fake_features: np.ndarray,
    *,
    num_bootstrap: int = DEFAULT_FVD_BOOTSTRAP,
    seed: int = 0,
    level: float = 0.95,
    features: str = FEATURE_VERSION,
) -> FVDReport:
    """FVD of two feature sets with its bias-shifted bootstrap interval (``num_bootstrap=0``: none).

    Equal counts are treated as paired clips (one index draw resamples both sets); unequal counts are
    resampled independently (seeds ``seed`` and ``seed + 1``).
    """
    real, fake = _check_features(real_features, "real_features"), _check_features(fake_features, "fake_features")
    if real.shape[1] != fake.shape[1]:
        raise ValueError(f"feature dimensions differ: real {real.shape[1]} vs fake {fake.shape[1]}")
    dim = real.shape[1]
    deficient = _warn_if_rank_deficient(len(real), dim, "real") | _warn_if_rank_deficient(len(fake), dim, "fake")
    value = _frechet(real, fake)
    paired = len(real) == len(fake)
    lo = hi = boot_mean = None
    if num_bootstrap > 0:
        idx_real = bootstrap_indices(len(real), num_bootstrap, seed)
        idx_fake = idx_real if paired else bootstrap_indices(len(fake), num_bootstrap, seed + 1)
        stats = np.array([_frechet_nuclear(real[ir], fake[jf]) for ir, jf in zip(idx_real, idx_fake)])
        boot_mean = float(np.mean(stats))
        raw_lo, raw_hi = percentile_interval(stats, level)
        bias = boot_mean - value
        lo, hi = max(raw_lo - bias, 0.0), max(raw_hi - bias, 0.0)
    return FVDReport(
        value=value,
        num_real=len(real),
        num_fake=len(fake),
        feature_dim=dim,
        covariance=COVARIANCE,
        rank_deficient=bool(deficient),
        ci_low=lo,
        ci_high=hi,
        ci_level=level,
        bootstrap_mean=boot_mean,
        bootstrap_samples=num_bootstrap,
        bootstrap_seed=seed,
        paired=paired,
        features=features,
    )
