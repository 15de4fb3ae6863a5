"""The board's table model, read by both renderers (``markdown``, ``page``) and by ``board``.

Columns, the ranking rule, the notes under each table, and ``Entry`` / ``SplitBoard`` built from
validated submissions. Ranking: FVD first, then PSNR to break ties, each in its own direction as
declared by the metrics registry (``h2r_bench.metrics.METRICS[name].higher_is_better``); a missing
value ranks last; equal keys share a rank. Oracles (recognised from their data by ``validate``) are
shown as a ceiling, without a rank.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

# Board columns: (metric name, header, decimals).
COLUMNS: tuple[tuple[str, str, int], ...] = (
    ("sr", "SR", 1),
    ("preference", "Preference", 1),
    ("exec_sr", "exec SR (auto, sim)", 1),  # automatic, sim-only: `h2r-bench execute`
    ("fvd", "FVD", 1),
    ("psnr", "PSNR", 2),
    ("ssim", "SSIM", 3),
    ("mse", "MSE", 4),
    ("embodiment", "Embodiment", 1),
)
RANK_BY: tuple[str, ...] = ("fvd", "psnr")
MODES: tuple[str, ...] = ("h2r", "hi2r")

# SR and preference are judged by raters, not computed by the evaluator: the metrics registry does not list them.
_NOT_IN_REGISTRY_HIGHER_IS_BETTER = {"sr": True, "preference": True}


def higher_is_better(name: str) -> bool:
    """Direction of metric ``name``, read from the metrics registry (``h2r_bench.metrics.METRICS``)."""
    from h2r_bench.metrics import METRICS

    if name in METRICS:
        return bool(METRICS[name].higher_is_better)
    return _NOT_IN_REGISTRY_HIGHER_IS_BETTER[name]


@dataclass(frozen=True)
class Cell:
    value: float | None
    ci95: tuple[float, float] | None = None
    reason: str | None = None


@dataclass
class Entry:
    """One submission as the board shows it."""

    method: str
    url: str | None
    baseline: bool
    mode: str
    split: str
    manifest_hash: str
    num_clips: int
    cells: dict[str, Cell]
    source: str
    oracle: bool = False  # recognised from the data (features equal to the reference, PSNR at its cap): a ceiling
    privileged: bool = False  # the model read the split's labels (keypoints, masks): the ceiling of its method
    tier: str = "self-reported"  # or "verified": `h2r-bench leaderboard verify` recomputed it from the videos
    rank: int | None = None  # None for an oracle: shown above the ranked entries, not ranked among them

    @property
    def tags(self) -> list[str]:
        flags = (("baseline", self.baseline), ("oracle", self.oracle), ("privileged", self.privileged))
        return [t for t, on in flags if on] + [self.tier]


@dataclass
class SplitBoard:
    split: str
    manifest_hash: str
    num_clips: int
    entries: list[Entry] = field(default_factory=list)
    label: str = ""  # the split name, plus the manifest hash when several versions have entries


def entry_from_submission(sub: dict[str, Any], source: str = "", facts=None) -> Entry:
    """The board's row of a validated submission; ``facts`` (``validate.Facts``) say oracle and tier."""
    m = sub["metrics"]
    cells = {}
    for name, _, _ in COLUMNS:
        agg = m["aggregates"].get(name)
        if not agg or agg.get("value") is None:
            cells[name] = Cell(None, None, (agg or {}).get("reason") or "not reported")
        else:
            ci = agg.get("ci95")
            cells[name] = Cell(float(agg["value"]), (float(ci[0]), float(ci[1])) if ci else None)
    meth = sub["method"]
    return Entry(meth["name"], meth["url"], meth["baseline"], m["mode"], m["split"], m["manifest_hash"],
                 m["num_clips"], cells, source, oracle=bool(facts and facts.oracle),
                 privileged=m["model"].get("privileged") is True, tier=facts.tier if facts else "self-reported")


def sort_key(entry: Entry) -> tuple:
    """Ascending key: better first, missing values last."""
    key: list[Any] = []
    for name in RANK_BY:
        v = entry.cells[name].value
        missing = v is None
        key += [missing, 0.0 if missing else (-v if higher_is_better(name) else v)]
    return tuple(key)


def rank_entries(entries: list[Entry]) -> list[Entry]:
    """Sort by (mode, oracles first, rank key, method name) and set ``rank`` within each mode (ties share
    a rank); oracles get no rank: they are the ceiling the methods are measured against."""
    order = {m: i for i, m in enumerate(MODES)}
    entries = sorted(entries, key=lambda e: (order.get(e.mode, len(order)), e.mode, not e.oracle, sort_key(e),
                                             e.method.lower()))
    prev: Entry | None = None
    pos = 0
    for e in entries:
        if e.oracle:
            e.rank = None
            continue
        pos = 1 if prev is None or prev.mode != e.mode else pos + 1
        tied = prev is not None and prev.mode == e.mode and sort_key(prev) == sort_key(e)
        e.rank = prev.rank if tied else pos
        prev = e
    return entries


def fmt_value(cell: Cell, decimals: int) -> str:
    if cell.value is None or not math.isfinite(cell.value):
        return "n/a"
    return f"{cell.value:.{decimals}f}"


def fmt_cell(cell: Cell, decimals: int) -> str:
    """``21.70 [20.90, 22.50]``, ``n/a``, or the bare value when there is no interval."""
    text = fmt_value(cell, decimals)
    if cell.value is not None and cell.ci95 is not None:
        text += f" [{cell.ci95[0]:.{decimals}f}, {cell.ci95[1]:.{decimals}f}]"
    return text


def arrow(name: str) -> str:
    return "↑" if higher_is_better(name) else "↓"


def ranking_rule() -> str:
    parts = [f"{name.upper()} ({'higher' if higher_is_better(name) else 'lower'} is better)" for name in RANK_BY]
    return (f"Ranked within each split and mode by {parts[0]}, ties broken by {', then '.join(parts[1:])}; "
            "a missing value ranks last and equal values share a rank.")


NOTES = (
    "FVD is the standard recipe (Kinetics-400 I3D logits averaged over time, Fréchet distance over the "
    "split's clips); it is **not comparable** to the single-digit FVDs published in the Mitty paper.",
    "`value [low, high]`: the 95% bootstrap interval over clips (percentile method, settings recorded in "
    "each submission) for PSNR, SSIM, MSE and embodiment; FVD: a paired bootstrap over clips shifted by its bias "
    "estimate (resampled sets hold duplicate clips, which inflates FVD); SR and preference: expert studies "
    "(`h2r-bench study`, given to `leaderboard build --human-scores`), bootstrap over clips / items.",
    "n/a: the metric was not computed; the submission records why. *oracle*: recognised from the data "
    "(generated I3D features equal to the reference, or PSNR at its cap on every clip): a ceiling, shown unranked. "
    "*privileged*: the model read the split's labels (ground-truth keypoints, masks): the ceiling of its own method.",
    "*verified*: `h2r-bench leaderboard verify` recomputed every number but exec SR from the prediction videos (their "
    "sha256 are in the submission) and checked the run record's mode; *self-reported*: consistent (aggregates, intervals and "
    "FVD recomputed from the rows and features), not recomputed from videos. SR and preference come only from "
    "expert-study scores files, never from a submission's own claim.",
    "exec SR is **automatic and sim-only**: the share of clips whose video, read by h2r-bench's pose estimator "
    "and followed by the Panda in H2R-Kitchen-v0, passes the simulator's success test (`h2r-bench execute`; its "
    "ceiling is the ground-truth video's exec SR).",
)


