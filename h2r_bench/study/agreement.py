"""Inter-rater agreement: Fleiss' kappa, Randolph's free-marginal kappa and raw agreement.

``counts`` is an (items, categories) matrix: how many raters put item i in category j; every item
has the same number of raters n >= 2. Raw agreement is the mean over items of the share of rater
pairs that agree (Fleiss' P-bar). Fleiss' chance term uses the observed category shares; Randolph's
uses 1/k for k categories (free-marginal), which stays meaningful when one category dominates.
"""

from __future__ import annotations

import numpy as np


def _check(counts: np.ndarray) -> tuple[np.ndarray, int]:
    counts = np.asarray(counts, dtype=np.float64)
    if counts.ndim != 2 or counts.shape[0] == 0 or counts.shape[1] < 2:
        raise ValueError(f"counts must be (items, categories >= 2), got {counts.shape}")
    per_item = counts.sum(axis=1)
    if not np.all(per_item == per_item[0]) or per_item[0] < 2:
        raise ValueError("every item needs the same number of raters, at least 2")
    return counts, int(per_item[0])


def raw_agreement(counts: np.ndarray) -> float:
    counts, n = _check(counts)
    return float((((counts * (counts - 1)).sum(axis=1)) / (n * (n - 1))).mean())


def fleiss_kappa(counts: np.ndarray) -> float | None:
    """Fleiss' kappa; None when chance agreement is 1 (every rating in one category)."""
    counts, n = _check(counts)
    p_bar = raw_agreement(counts)
    shares = counts.sum(axis=0) / counts.sum()
    p_e = float((shares**2).sum())
    return None if p_e >= 1.0 else (p_bar - p_e) / (1.0 - p_e)


def randolph_kappa(counts: np.ndarray) -> float:
    counts, _ = _check(counts)
    k = counts.shape[1]
    return (raw_agreement(counts) - 1.0 / k) / (1.0 - 1.0 / k)


def agreement(counts: np.ndarray) -> dict[str, float | int | None]:
    counts, n = _check(counts)
    return {"fleiss_kappa": fleiss_kappa(counts), "randolph_kappa": randolph_kappa(counts),
            "raw_agreement": raw_agreement(counts), "unanimous": float((counts.max(axis=1) == n).mean()),
            "items": int(counts.shape[0]), "raters_per_item": n, "categories": int(counts.shape[1])}
