"""``h2r-bench leaderboard verify``: recompute a submission from its prediction videos, then record it.

What ``verify`` proves, and what it cannot:

* **numbers and clip set**: the predictions folder, evaluated against the split (present locally,
  same manifest hash), gives the submission's per-clip rows, aggregates, intervals, I3D features and
  FVD; the sha256 of every prediction file is recorded, so anyone holding the videos can check again.
* **mode**: a video cannot show which inputs made it. ``verify`` checks what data can show:
  the run record (``run.json`` beside the predictions, written by ``h2r-bench run``) must name the
  same mode, split and manifest; an ``h2r`` claim is refused when every generated first frame
  reproduces the reference's first frame (>= ``FIRST_FRAME_DB``), which is ``hi2r``'s input; and
  with ``--rerun`` a registered deterministic model is run again in the claimed mode and must
  regenerate the same frames -- the only proof of mode, for models that can be rerun. Without
  ``--rerun`` the mode of an outside model rests on its run record.

* **exec SR**: the predictions are executed again in H2R-Kitchen-v0 (``h2r_bench.policy.execute``) and must
  give the submission's per-clip successes; with ``execute=False`` the record says exec SR was not
  re-executed, and the board shows it as self-reported.

The result is a record for the board's side (``verified``: ``<board>/verified/<entry>.json``, written by
the CLI), never a block inside the submission: its digest binds it to the method, metrics and features
it saw, and editing any of them afterwards drops the entry back to *self-reported*.
"""

from __future__ import annotations

import logging
import math
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from h2r_bench.errors import SubmissionError
from h2r_bench.metrics.registry import METRICS

log = logging.getLogger(__name__)
FIRST_FRAME_DB = 50.0  # a first frame this close to the reference's was given, not generated
ROW_REL_TOL = 1e-5
FEATURE_ATOL = 1e-3
TOOL = "h2r-bench leaderboard verify"


def _close(a: float | None, b: float | None, rel: float, abs_: float = 1e-9) -> bool:
    if a is None or b is None:
        return a is b
    return math.isclose(a, b, rel_tol=rel, abs_tol=abs_)


# Not recomputed from the videos: a model's own diagnostics (unscored) and what the metrics registry says the
# evaluator does not compute (exec SR needs the simulator, `h2r-bench execute`; SR and preference come from
# studies); the validator still checks exec SR against its per-clip rows.
NOT_RECOMPUTED = frozenset({"diagnostics"} | {n for n, m in METRICS.items() if not m.recomputed_by_verify})


def compare_results(sub: dict[str, Any], result: dict[str, Any], features: np.ndarray) -> list[str]:
    """Where the recomputed ``result`` differs from the submission (empty when every number agrees)."""
    from h2r_bench.leaderboard.features import decode_features
    from h2r_bench.leaderboard.validate import FVD_ABS_TOL, FVD_REL_TOL

    m = sub["metrics"]
    problems: list[str] = []
    for i, (mine, theirs) in enumerate(zip(result["per_clip"], m["per_clip"], strict=True)):
        keys = set(mine) | set(theirs)
        for key in sorted(keys - {"clip_id"} - NOT_RECOMPUTED):
            if not _close(mine.get(key), theirs.get(key), ROW_REL_TOL):
                problems.append(f"metrics.per_clip[{i}].{key}: submitted {theirs.get(key)!r}, recomputed {mine.get(key)!r}")
    for name, agg in m["aggregates"].items():
        if name in NOT_RECOMPUTED:
            continue
        got = result["aggregates"].get(name)
        rel, abs_ = (FVD_REL_TOL, FVD_ABS_TOL) if name == "fvd" else (ROW_REL_TOL, 1e-9)
        value, ci = (agg or {}).get("value"), (agg or {}).get("ci95")
        new_value, new_ci = (got or {}).get("value"), (got or {}).get("ci95")
        if not _close(value, new_value, rel, abs_):
            problems.append(f"metrics.aggregates.{name}.value: submitted {value!r}, recomputed {new_value!r}")
        elif ci is not None and (new_ci is None or not all(_close(a, b, rel, abs_) for a, b in zip(ci, new_ci))):
            problems.append(f"metrics.aggregates.{name}.ci95: submitted {ci}, recomputed {new_ci}")
        floor, new_floor = ((agg or {}).get("floor") or {}).get("value"), ((got or {}).get("floor") or {}).get("value")
        if not _close(floor, new_floor, rel, abs_):
            problems.append(f"metrics.aggregates.{name}.floor.value: submitted {floor!r}, recomputed {new_floor!r}")
    submitted, errs = decode_features(sub["features"], len(m["per_clip"]), "features")
    problems += errs
    if submitted is not None and not np.allclose(submitted, features, rtol=FEATURE_ATOL, atol=FEATURE_ATOL):
        worst = float(np.max(np.abs(submitted - features)))
        problems.append(f"features: differ from the features of the prediction videos (max abs difference {worst:.3g})")
    return problems


def _psnr(a: np.ndarray, b: np.ndarray) -> float:
    mse = float(np.mean((a.astype(np.float64) / 255 - b.astype(np.float64) / 255) ** 2))
    return 100.0 if mse <= 1e-10 else 10 * math.log10(1.0 / mse)


def mode_evidence(sub: dict[str, Any], pred_dir: Path, split, oracle: bool) -> tuple[list[str], list[str]]:
    """(evidence lines, problems) about the claimed mode, from the run record and the first frames."""
    import json

    from h2r_bench.dataset.loader import PairedClipDataset
    from h2r_bench.predictions import load_prediction

    m = sub["metrics"]
    mode = m["mode"]
    evidence: list[str] = []
    problems: list[str] = []
    record_path = Path(pred_dir).resolve().parent / "run.json"
    if record_path.is_file():
        record = json.loads(record_path.read_text())
        differs = [k for k in ("mode", "split", "manifest_hash") if record.get(k) != m[k]]
        if differs:
            problems += [f"mode: the run record {record_path} says {k} {record.get(k)!r}, the submission {m[k]!r}"
                         for k in differs]
        else:
            evidence.append(f"run record: `h2r-bench run --model {record.get('model')}` in mode {record.get('mode')} "
                            f"on {record.get('split')} (seed {record.get('seed')})")
    else:
        evidence.append("no run record beside the predictions: the mode is as submitted")
    dataset = PairedClipDataset(split.root)
    first = [_psnr(load_prediction(pred_dir, row["clip_id"])[0], dataset.video(row["clip_id"])[0]) for row in m["per_clip"]]
    median = float(np.median(first))
    if oracle:
        evidence.append(f"oracle: the predictions are the reference videos (median first-frame PSNR {median:.1f} dB); "
                        "the mode is moot")
    elif mode == "h2r":
        if min(first) >= FIRST_FRAME_DB:
            problems.append(f"mode: claims h2r, but every generated first frame reproduces the reference's first frame "
                            f"(>= {FIRST_FRAME_DB:g} dB, median {median:.1f} dB): that is hi2r's input")
        else:
            evidence.append(f"h2r: generated first frames are not copies of the reference's (median PSNR {median:.1f} dB)")
    else:
        evidence.append(f"hi2r: the first robot frame is allowed; the data cannot show whether it was used "
                        f"(median first-frame PSNR {median:.1f} dB)")
    return evidence, problems


def rerun_matches(sub: dict[str, Any], pred_dir: Path, split, device: str = "cpu") -> tuple[str | None, list[str]]:
    """Regenerate with the registered model of the run record in the claimed mode; (evidence, problems)."""
    import json

    from h2r_bench.dataset.loader import PairedClipLoader
    from h2r_bench.models import ModelInput, load_model
    from h2r_bench.predictions import load_prediction
    from h2r_bench.protocol import clip_seed

    record_path = Path(pred_dir).resolve().parent / "run.json"
    if not record_path.is_file():
        return None, [f"--rerun: no run record at {record_path}; it names the model and its options"]
    record = json.loads(record_path.read_text())
    model = load_model(record["model"], device=device, **(record.get("model_args") or {}))
    mode = sub["metrics"]["mode"]
    ids = [row["clip_id"] for row in sub["metrics"]["per_clip"]]
    differ = []
    for batch in PairedClipLoader(split.root, batch_size=1, clip_ids=ids, with_labels=model.uses_privileged):
        inputs = ModelInput.from_batch(batch, mode, [clip_seed(record.get("seed", 0), c) for c in batch.clip_ids],
                                       with_reference=model.uses_reference, with_privileged=model.uses_privileged)
        videos = model.check_output(model.generate(inputs), inputs).cpu().numpy()
        for clip_id, video in zip(batch.clip_ids, videos, strict=True):
            if not np.array_equal(video, load_prediction(pred_dir, clip_id)):
                differ.append(clip_id)
    if differ:
        return None, [f"mode: --rerun of {record['model']} in mode {mode} does not regenerate {len(differ)} clip(s): "
                      f"{', '.join(differ[:5])}"]
    return f"rerun: {record['model']} in mode {mode} regenerates every prediction frame for frame", []


def reexecute(sub: dict[str, Any], pred_dir: Path, local) -> tuple[dict[str, Any], list[str]]:
    """Run the predictions again in the simulator (``h2r-bench execute``); (exec_sr record, problems)."""
    import json
    import tempfile

    from h2r_bench.policy.execute import ROWS_FILE, execute

    rows = sub["metrics"]["per_clip"]
    with tempfile.TemporaryDirectory(prefix="h2r-verify-") as tmp:
        summary = execute(pred_dir, str(local.root), Path(tmp), seed=sub["metrics"]["bootstrap"]["seed"], progress=False)
        done = {r["clip_id"]: r for r in map(json.loads, (Path(tmp) / ROWS_FILE).read_text().splitlines())}
    problems = [f"metrics.per_clip[{i}].exec_sr: submitted {row['exec_sr']!r}, re-executed "
                f"{100.0 if done[row['clip_id']]['success'] else 0.0}"
                for i, row in enumerate(rows) if row["exec_sr"] != (100.0 if done[row["clip_id"]]["success"] else 0.0)]
    return {"re_executed": True, "value": summary["exec_sr"]["value"], "estimator": summary["estimator"]}, problems


def verify_submission(
    path: str | Path, pred_dir: str | Path, *, split: str | None = None, board_dir: str | Path | None = None,
    rerun: bool = False, execute: bool | None = None, device: str = "cpu", clip_weights: Path | None = None,
    dreamsim_weights: Path | None = None, name: str | None = None,
) -> tuple[dict[str, Any], dict[str, Any]]:
    """Recompute ``path`` from ``pred_dir``; return ``(submission, record)`` (``verified.write_record`` stores the
    record on the board's side), or raise ``SubmissionError`` listing every difference. ``execute``: re-execute
    exec SR (default: when the submission has one); ``False`` records it as not re-executed. ``name``: the
    method's name on the board, replacing the submission's (a second entry of one model needs its own)."""
    from h2r_bench import __version__
    from h2r_bench.evaluate import EvalConfig, evaluate
    from h2r_bench.leaderboard.validate import validate_entry
    from h2r_bench.leaderboard.verified import record_digest
    from h2r_bench.predictions import check_predictions, prediction_hashes
    from h2r_bench.splits import resolve_split

    sub, facts = validate_entry(path, board_dir=board_dir)  # cheap refusals and consistency first
    sub = dict(sub, verification=None)  # a submission's own block proves nothing; the record is the board's
    if name is not None:
        from h2r_bench.text import check_name

        sub["method"] = {**sub["method"], "name": check_name(name, "--name")}
    m = sub["metrics"]
    local = resolve_split(split or m["split"])
    if local.manifest_hash != m["manifest_hash"]:
        raise SubmissionError(path, [f"metrics.manifest_hash: {m['manifest_hash']} but the local split {local.name} at "
                                     f"{local.root} has {local.manifest_hash}; pass --split with the right data"])
    pred_dir = Path(pred_dir)
    ids = [row["clip_id"] for row in m["per_clip"]]
    check_predictions(pred_dir, ids)
    hashes = prediction_hashes(pred_dir, ids)
    boot = m["bootstrap"]
    used = set((m["aggregates"].get("embodiment") or {}).get("components") or [])  # recompute those, no others
    config = EvalConfig(bootstrap_samples=boot["num_samples"], fvd_bootstrap_samples=boot.get("fvd_num_samples", 200),
                        seed=boot["seed"], level=boot["level"], device=device,
                        clip_weights=clip_weights if "clip_similarity" in used else "off",
                        dreamsim_weights=dreamsim_weights if "dreamsim_similarity" in used else "off")
    result = evaluate(pred_dir, local, config=config, clip_ids=ids, model_info=m["model"], mode=m["mode"])
    problems = compare_results(sub, result, result["_features"]["generated"].astype(np.float64))
    evidence, mode_problems = mode_evidence(sub, pred_dir, local, facts.oracle)
    problems += mode_problems
    if rerun and not mode_problems:
        line, rerun_problems = rerun_matches(sub, pred_dir, local, device)
        problems += rerun_problems
        if line:
            evidence.append(line)
    has_exec = any("exec_sr" in row for row in m["per_clip"])
    exec_sr: dict[str, Any] = {"re_executed": False, "reason": "no exec SR in the submission"}
    if has_exec and execute is False:
        exec_sr["reason"] = "not re-executed (verify --no-execute): exec SR is self-reported"
    elif has_exec and not problems:
        exec_sr, exec_problems = reexecute(sub, pred_dir, local)
        problems += exec_problems
    if problems:
        raise SubmissionError(path, problems)
    record = {
        "tool": TOOL, "h2r_bench": __version__, "verified_utc": datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "split": m["split"], "manifest_hash": m["manifest_hash"], "mode": {"claimed": m["mode"], "evidence": evidence},
        "numbers_sha256": record_digest(sub), "predictions": hashes, "exec_sr": exec_sr,
    }
    return sub, record
