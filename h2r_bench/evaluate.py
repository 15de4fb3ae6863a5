"""The evaluator: a folder of ``<clip_id>.mp4`` predictions against a split -> ``metrics.json``.

Clips are streamed (:mod:`h2r_bench.scoring`): prefetch workers decode the prediction and the
reference, compute PSNR / SSIM / MSE and the network inputs of the next clips while the I3D forward
runs on the current one, so memory stays flat in the number of clips and the run costs little more
than its forwards. Under ``torchrun`` every rank scores its shard and the per-clip values and
features are gathered through ``torch.distributed`` (no torchmetrics on this path: it would cost
~1 GB and ~5 s of imports); rank 0 sorts them back into manifest order, so the numbers equal a
single-process run. Real-video I3D features are cached per split manifest hash.

The returned dict is ``metrics.json``'s content plus ``"_features"``: ``{"generated", "reference"}``,
float32 ``(N, 400)`` I3D features in ``per_clip`` order, for the leaderboard's checks; keys that start
with ``_`` are never written to ``metrics.json``.
"""

from __future__ import annotations

import logging
import warnings
from dataclasses import dataclass, replace
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from h2r_bench.errors import RankDeficientCovarianceWarning
from h2r_bench.metrics.bootstrap import bootstrap_ci
from h2r_bench.predictions import check_predictions
from h2r_bench.protocol import PROTOCOL
from h2r_bench.results import FORMAT, FORMAT_VERSION, environment
from h2r_bench.splits import LocalSplit, cache_home

log = logging.getLogger(__name__)

FLOOR = "floor:"  # a scorer's column of the reference video itself (the trajectory metrics' floor)
REASON_MAX = 500  # the submission schema's bound on an n/a reason (the full text stays in embodiment_status)


def default_cache_dir() -> Path:
    """Where real-video I3D features are cached: ``<cache home>/features``."""
    return cache_home() / "features"


@dataclass
class EvalConfig:
    """How to evaluate: weights of the optional components, cache, bootstrap settings, device."""

    resample: bool = False
    cache_dir: Path | None = None
    clip_weights: str | Path | None = None  # hub id or local dir (default openai/clip-vit-base-patch32), or "off"
    dreamsim_weights: str | Path | None = None  # DreamSim cache dir (default <cache home>/weights/dreamsim), or "off"
    human_scores: Path | None = None
    bootstrap_samples: int = 1000
    fvd_bootstrap_samples: int = 200
    seed: int = 0
    level: float = 0.95
    device: str = "cpu"
    progress: bool = True


def _aggregate(values: np.ndarray, config: EvalConfig) -> dict[str, Any]:
    lo, hi = bootstrap_ci(values, num_samples=config.bootstrap_samples, seed=config.seed, level=config.level)
    return {"value": float(values.mean()), "ci95": [lo, hi], "n": int(len(values))}


def _why_unavailable(status: dict[str, Any]) -> str:
    parts = [status.get("reason", "unavailable")]
    if status.get("path"):
        parts.append(f"looked in {status['path']}")
    if status.get("how_to_fix"):
        parts.append(status["how_to_fix"])
    return _short("; ".join(parts))


def _short(reason: str) -> str:
    return reason if len(reason) <= REASON_MAX else reason[: REASON_MAX - 3] + "..."


def make_scorers(split: LocalSplit, config: EvalConfig) -> list:
    """One scorer per group of the metrics registry that the evaluator computes (``GROUPS[g].scorer``)."""
    import importlib

    from h2r_bench.metrics.registry import GROUPS

    scorers = []
    for group in GROUPS.values():
        if group.scorer:
            module, name = group.scorer.split(":")
            scorers.append(getattr(importlib.import_module(module), name).from_config(split, config))
    return scorers


def _score_shard(pred_dir: Path, split: LocalSplit, shard: list[str], position: dict[str, int], config: EvalConfig,
                 scorers: list, columns: list[str]):
    """Per-clip values and I3D features of this rank's clips (:func:`h2r_bench.scoring.score_shard`)."""
    import torch

    from h2r_bench.metrics.feature_cache import FeatureCache
    from h2r_bench.metrics.fvd import I3DFeatureExtractor
    from h2r_bench.scoring import score_shard, thread_budget

    budget = thread_budget(config.device, torch.get_num_threads())
    cache = FeatureCache(config.cache_dir or default_cache_dir())

    def make_extractor():  # one clip per forward: cold and warm runs agree bit for bit
        return I3DFeatureExtractor(device=config.device)

    return score_shard(pred_dir, split, shard, position, make_extractor=make_extractor, cache=cache,
                       cache_key=split.manifest_hash.replace(":", "-"), scorers=scorers, columns=columns,
                       budget=budget, resample=config.resample, progress=config.progress)


def _per_clip_rows(clip_ids: list[str], columns: list[str], values: np.ndarray, components: list[str]) -> list[dict]:
    """The ``per_clip`` rows of metrics.json, in manifest order and the registry's column order: the one place a
    row is assembled (floor columns stay out of the rows)."""
    from h2r_bench.metrics.embodiment import embodiment_score
    from h2r_bench.metrics.registry import METRICS

    order = [name for name in METRICS if name in columns or (name == "embodiment" and components)]
    rows = []
    for i, clip_id in enumerate(clip_ids):
        found = {c: float(values[i, j]) for j, c in enumerate(columns) if not c.startswith(FLOOR)}
        if components:
            found["embodiment"] = embodiment_score({c: found[c] for c in components}).value
        rows.append({"clip_id": clip_id, **{name: found[name] for name in order}})
    return rows


def _fvd_aggregate(real: np.ndarray, fake: np.ndarray, config: EvalConfig):
    """(aggregates.fvd, the FVD report or None); n/a with the reason below two clips (a covariance needs two)."""
    from h2r_bench.checks import MIN_FVD_CLIPS
    from h2r_bench.metrics.fvd import fvd_report

    if len(fake) < MIN_FVD_CLIPS:
        reason = (f"FVD needs at least {MIN_FVD_CLIPS} clips (a feature covariance); {len(fake)} evaluated")
        log.warning("%s: FVD is n/a", reason)
        return {"value": None, "reason": reason}, None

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
) -> dict[str, Any] | None:
    """Evaluate predictions; returns the metrics.json dict (+ ``_features``) on rank 0 (None on other ranks)."""
    from h2r_bench.metrics.pixel import PSNR_CAP_DB
    from h2r_bench.metrics.registry import EMBODIMENT_COMPONENTS, METRICS
    from h2r_bench.scoring import gather_shards

    config = config or EvalConfig()
    config = replace(config, cache_dir=config.cache_dir or default_cache_dir())
    all_ids = list(clip_ids) if clip_ids is not None else split.clip_ids
    shard = all_ids[rank::world_size]
    # Each rank checks its own shard (nodes need not share a disk); other shards' files are allowed.
    check_predictions(pred_dir, shard, resample=config.resample, split_ids=all_ids)
    study = None
    if config.human_scores is not None:  # an expert-study scores file carries SR / preference / human scores
        from h2r_bench.study.scores import is_scores_file, method_scores

        if is_scores_file(config.human_scores):
            study = method_scores(config.human_scores, (model_info or {}).get("name"), mode, split.manifest_hash,
                                  all_ids, pred_dir=pred_dir)  # bound to the rated videos by their sha256
            config = replace(config, human_scores=study.human_score)
    scorers = make_scorers(split, config)
    unavailable = {s.group: s.status() for s in scorers if s.status() is not None}
    active = [s for s in scorers if s.group not in unavailable]
    columns = [name for s in active for name in s.names]
    embodiment = next(s for s in scorers if s.group == "embodiment")
    status = embodiment.status_by_component()
    components = [c for c in EMBODIMENT_COMPONENTS if c in columns]
    position = {cid: i for i, cid in enumerate(all_ids)}
    shard_config = config if rank == 0 else replace(config, progress=False)  # one progress bar

    scores = gather_shards(_score_shard(pred_dir, split, shard, position, shard_config, active, columns), config.device)
    if rank != 0:
        return None
    order = np.argsort(scores.positions, kind="stable")
    if len(order) != len(all_ids) or np.any(scores.positions[order] != np.arange(len(all_ids))):
        raise RuntimeError(f"gathered {len(order)} clips, expected {len(all_ids)}: a rank lost clips")
    values, real, fake = scores.values[order], scores.real[order], scores.fake[order]
    per_clip = _per_clip_rows(all_ids, columns, values, components)

    aggregates: dict[str, Any] = {}
    for name, info in METRICS.items():  # the registry's order
        if info.level == "set":
            aggregates[name], fvd = _fvd_aggregate(real, fake, config)
        elif info.level == "study":
            aggregates[name] = (getattr(study, name, None) if study else None)
        elif name in per_clip[0]:
            aggregates[name] = _aggregate(np.array([row[name] for row in per_clip]), config)
            if FLOOR + name in columns:
                floor = values[:, columns.index(FLOOR + name)]
                aggregates[name]["floor"] = {**_aggregate(floor, config),
                                             "note": "the same metric on the reference videos: the estimator's own error"}
        elif name in status:  # an embodiment component: its own reason
            aggregates[name] = {"value": None, "reason": _why_unavailable(status[name])}
        elif info.group in unavailable:
            aggregates[name] = {"value": None, "reason": _short(str(unavailable[info.group]))}
    unavailable_components = {c: _why_unavailable(status[c]) for c in EMBODIMENT_COMPONENTS if c not in components}
    aggregates["embodiment"].update(components=components, unavailable=unavailable_components)
    if aggregates.get("preference") is None:
        aggregates.pop("preference", None)

    return {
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
        **({"human_study": study.source} if study else {}),
        **({"fvd": fvd.to_dict()} if fvd is not None else {}),
        "environment": environment(config.device, world_size),
        "created_utc": datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
        # In memory only (write_metrics drops "_" keys): the I3D features, per_clip order, for submissions.
        "_features": {"generated": fake.astype(np.float32), "reference": real.astype(np.float32)},
    }
