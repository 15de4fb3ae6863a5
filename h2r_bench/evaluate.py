"""The evaluator: a folder of ``<clip_id>.mp4`` predictions against a split -> ``metrics.json``.

Clips are streamed one at a time (decode prediction and reference, per-clip metrics, I3D features),
so memory stays flat in the number of clips. Per-clip values and features live in a torchmetrics
state (``dist_reduce_fx="cat"``): under ``torchrun`` every rank evaluates its shard, the states sync
through torch.distributed, and rank 0 sorts them back into manifest order, so the numbers equal a
single-process run. Real-video I3D features are cached per split manifest hash.
"""

from __future__ import annotations

import logging
import warnings
from dataclasses import dataclass, replace
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torchmetrics import Metric
from torchmetrics.utilities import dim_zero_cat
from tqdm import tqdm

from h2r_bench.dataset.loader import PairedClipDataset
from h2r_bench.errors import RankDeficientCovarianceWarning
from h2r_bench.metrics.bootstrap import bootstrap_ci
from h2r_bench.predictions import check_predictions, load_prediction
from h2r_bench.protocol import PROTOCOL
from h2r_bench.results import FORMAT, FORMAT_VERSION, environment
from h2r_bench.splits import LocalSplit, cache_home

log = logging.getLogger(__name__)

PIXEL = ("psnr", "ssim", "mse")
EMBODIMENT_COMPONENTS = ("clip_similarity", "dreamsim_similarity", "human_score")


def default_cache_dir() -> Path:
    """Where real-video I3D features are cached: ``<cache home>/features``."""
    return cache_home() / "features"


@dataclass
class EvalConfig:
    """How to evaluate: weights of the optional components, cache, bootstrap settings, device."""

    resample: bool = False
    cache_dir: Path | None = None
    clip_weights: Path | None = None
    dreamsim_weights: Path | None = None
    human_scores: Path | None = None
    bootstrap_samples: int = 1000
    fvd_bootstrap_samples: int = 200
    seed: int = 0
    level: float = 0.95
    device: str = "cpu"
    progress: bool = True


class PerClipStore(Metric):
    """Per-clip metric values and I3D features keyed by the clip's manifest index."""

    full_state_update = False
    higher_is_better = None

    def __init__(self, num_columns: int, **kwargs):
        super().__init__(**kwargs)
        self.num_columns = num_columns
        for name in ("index", "values", "real", "fake"):
            self.add_state(name, default=[], dist_reduce_fx="cat")

    def update(self, index: int, values: np.ndarray, real: np.ndarray, fake: np.ndarray) -> None:
        self.index.append(torch.tensor([index], dtype=torch.int64))
        self.values.append(torch.as_tensor(values, dtype=torch.float64).reshape(1, self.num_columns))
        self.real.append(torch.as_tensor(real, dtype=torch.float64).reshape(1, -1))
        self.fake.append(torch.as_tensor(fake, dtype=torch.float64).reshape(1, -1))

    def compute(self) -> dict[str, np.ndarray]:
        index = dim_zero_cat(self.index).numpy()
        order = np.argsort(index, kind="stable")
        out = {"index": index[order]}
        for name in ("values", "real", "fake"):
            out[name] = dim_zero_cat(getattr(self, name)).numpy()[order]
        return out


def _aggregate(values: np.ndarray, config: EvalConfig) -> dict[str, Any]:
    lo, hi = bootstrap_ci(values, num_samples=config.bootstrap_samples, seed=config.seed, level=config.level)
    return {"value": float(values.mean()), "ci95": [lo, hi], "n": int(len(values))}


def _why_unavailable(status: dict[str, Any]) -> str:
    parts = [status.get("reason", "unavailable")]
    if status.get("path"):
        parts.append(f"looked in {status['path']}")
    if status.get("how_to_fix"):
        parts.append(status["how_to_fix"])
    return "; ".join(parts)


def _score_shard(pred_dir: Path, split: LocalSplit, shard: list[str], position: dict[str, int], config: EvalConfig,
                 scorer, columns: list[str]) -> PerClipStore:
    """Per-clip values and I3D features of this rank's clips, streamed one clip at a time."""
    from h2r_bench.metrics.feature_cache import FeatureCache
    from h2r_bench.metrics.fvd import I3DFeatureExtractor
    from h2r_bench.metrics.pixel import pixel_metrics

    extractor = I3DFeatureExtractor(device=config.device)
    cache = FeatureCache(config.cache_dir or default_cache_dir())
    cache_key = split.manifest_hash.replace(":", "-")
    dataset = PairedClipDataset(split.root)
    store = PerClipStore(len(columns))
    for clip_id in tqdm(shard, desc=f"evaluating {split.name}", unit="clip", disable=not config.progress):
        pred = load_prediction(pred_dir, clip_id, resample=config.resample)
        ref = dataset.video(clip_id)
        real = cache.get(cache_key, clip_id)
        if real is None:
            real = extractor(ref[None])[0]
            cache.put(cache_key, clip_id, real)
        fake = extractor(pred[None])[0]
        row = pixel_metrics(pred, ref)
        row.update(scorer.score(pred, ref, clip_id))
        store.update(position[clip_id], np.array([row[c] for c in columns]), real, fake)
    return store


def _fvd_aggregate(real: np.ndarray, fake: np.ndarray, config: EvalConfig):
    from h2r_bench.metrics.fvd import fvd_report

    with warnings.catch_warnings():  # one line below instead of one warning per feature set
        warnings.simplefilter("ignore", RankDeficientCovarianceWarning)
        fvd = fvd_report(real, fake, num_bootstrap=config.fvd_bootstrap_samples, seed=config.seed, level=config.level)
    if fvd.rank_deficient:
        log.warning("FVD over %d clips, fewer than the %d feature dims: the covariance is rank-deficient, so FVD is "
                    "biased upward; compare FVDs only at equal clip counts", fvd.num_fake, fvd.feature_dim)
    log.info("FVD %.2f over %d clips", fvd.value, fvd.num_fake)
    aggregate = {
        "value": fvd.value, "ci95": [fvd.ci_low, fvd.ci_high] if fvd.ci_low is not None else None, "n": fvd.num_fake,
        "note": f"standard FVD: Kinetics-400 I3D logits averaged over time, {fvd.covariance}, "
                f"{fvd.num_real} real vs {fvd.num_fake} generated clips"
                + ("; fewer clips than the 400 feature dims, covariance rank-deficient" if fvd.rank_deficient else "")
                + "; not comparable to the single-digit values of the Mitty paper",
    }
    return aggregate, fvd


def evaluate(
    pred_dir: Path,
    split: LocalSplit,
    *,
    config: EvalConfig | None = None,
    clip_ids: list[str] | None = None,
    model_info: dict[str, Any] | None = None,
    mode: str | None = None,
    rank: int = 0,
    world_size: int = 1,
    diagnostics: dict[str, dict[str, Any]] | None = None,
) -> dict[str, Any] | None:
    """Evaluate predictions; returns the metrics.json dict on rank 0 (None on other ranks).

    ``diagnostics``: a model's own per-clip failure counts (clip id -> dict), merged into the
    per-clip rows and summed in ``metrics.json["diagnostics"]``; never scored.
    """
    from h2r_bench.metrics.embodiment import EmbodimentScorer, embodiment_score
    from h2r_bench.metrics.pixel import PSNR_CAP_DB

    config = config or EvalConfig()
    all_ids = list(clip_ids) if clip_ids is not None else split.clip_ids
    shard = all_ids[rank::world_size]
    # Each rank checks its own shard (nodes need not share a disk); other shards' files are allowed.
    check_predictions(pred_dir, shard, resample=config.resample, split_ids=all_ids)
    scorer = EmbodimentScorer(config.clip_weights, config.dreamsim_weights, config.human_scores, device=config.device)
    status = scorer.status()
    components = [c for c in EMBODIMENT_COMPONENTS if status[c]["available"]]
    columns = [*PIXEL, *components]
    position = {cid: i for i, cid in enumerate(all_ids)}
    shard_config = config if rank == 0 else replace(config, progress=False)  # one progress bar

    store = _score_shard(pred_dir, split, shard, position, shard_config, scorer, columns)
    result = store.compute()  # syncs the states across ranks when torch.distributed is initialised
    if rank != 0:
        return None
    if len(result["index"]) != len(all_ids) or np.any(result["index"] != np.arange(len(all_ids))):
        raise RuntimeError(f"gathered {len(result['index'])} clips, expected {len(all_ids)}: a rank lost clips")

    values = result["values"]
    per_clip = []
    for i, clip_id in enumerate(all_ids):
        row = {"clip_id": clip_id, **{c: float(values[i, j]) for j, c in enumerate(columns)}}
        if components:
            row["embodiment"] = embodiment_score({c: row[c] for c in components}).value
        if diagnostics and clip_id in diagnostics:
            row["diagnostics"] = diagnostics[clip_id]
        per_clip.append(row)

    aggregates: dict[str, Any] = {c: _aggregate(values[:, j], config) for j, c in enumerate(columns)}
    aggregates["fvd"], fvd = _fvd_aggregate(result["real"], result["fake"], config)
    unavailable = {c: _why_unavailable(status[c]) for c in EMBODIMENT_COMPONENTS if c not in components}
    if components:
        emb = np.array([r["embodiment"] for r in per_clip])
        aggregates["embodiment"] = {**_aggregate(emb, config), "components": components, "unavailable": unavailable}
    else:
        aggregates["embodiment"] = {"value": None, "reason": "no embodiment component available",
                                    "components": [], "unavailable": unavailable}
    aggregates["sr"] = None  # task success rate comes from expert judgments (human-study tools)
    for name in unavailable:
        aggregates[name] = {"value": None, "reason": unavailable[name]}

    result = {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "split": split.name,
        "manifest_hash": split.manifest_hash,
        "model": model_info or {"name": Path(pred_dir).name, "description": "predictions folder", "weights": None},
        "mode": mode,
        "protocol": PROTOCOL.to_dict(),
        "num_clips": len(per_clip),
        "per_clip": per_clip,
        "aggregates": aggregates,
        "bootstrap": {"num_samples": config.bootstrap_samples, "fvd_num_samples": config.fvd_bootstrap_samples,
                      "seed": config.seed, "level": config.level, "method": "percentile"},
        "psnr_cap_db": PSNR_CAP_DB,
        "embodiment_status": status,
        "fvd": fvd.to_dict(),
        "environment": environment(config.device, world_size),
        "created_utc": datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
    }
    if diagnostics:
        result["diagnostics"] = sum_diagnostics([r["diagnostics"] for r in per_clip if "diagnostics" in r])
    return result


def sum_diagnostics(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Numeric per-clip diagnostics summed over clips (booleans count the clips where true)."""
    sums: dict[str, float] = {}
    for row in rows:
        for key, value in row.items():
            if isinstance(value, bool | int | float):
                sums[key] = sums.get(key, 0) + value
    return {"sums": sums, "clips": len(rows)}
