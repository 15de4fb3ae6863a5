"""``h2r-bench leaderboard verify``: recompute a submission from its prediction videos, then record and sign it.

What ``verify`` proves, and what it cannot:

* **numbers and clip set**: the predictions folder, evaluated against the split (present locally,
  same manifest hash), gives the submission's per-clip rows, aggregates, intervals, I3D features and
  FVD; the sha256 of every prediction file is recorded, so anyone holding the videos can check again.
* **mode** (``mode_check``): a video cannot show which inputs made it. The run record (``run.json`` beside the
  predictions) must name the same mode, split and manifest; an ``h2r`` claim is refused when generated first
  frames reproduce the reference's first frame (hi2r's input), lossy re-encodes included; and with ``--rerun``
  a built-in deterministic model is run again in the claimed mode and must regenerate the same frames
  (``rerun``: never a model, endpoint, path or ``module:Class`` that the submitter's files name).
* **exec SR** (sim splits): verify executes the predictions in H2R-Kitchen-v0 itself (``h2r_bench.policy.execute``),
  whether the submission carries exec SR or not, and the verified submission carries the numbers verify computed,
  never the submitted ones: a claim that differs gains nothing, and the record says on how many clips and by how
  much (``exec_sr.submitted_differed``). A difference is not refused because an honest one happens: a rollout
  follows contacts, so a pose read moved by 1e-12 m (another machine's floating point) moved exec progress by up
  to 0.46 on 2 of 24 copy-human clips of sim-h2r/test. ``execute=False`` leaves the entry not executed by verify
  (self-reported exec SR, or none).

The result is a record for the board's side (``verified``: ``<board>/verified/<entry>.json``, written by
the CLI), never a block inside the submission: its digest binds it to the method, metrics and features
it saw, and the maintainers' Ed25519 signature (``signing``) makes it the board's; without the private
key it is an unsigned report that gives no tier.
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
ROW_REL_TOL = 1e-5
FEATURE_ATOL = 1e-3
TOOL = "h2r-bench leaderboard verify"
EXECUTION = tuple(n for n, m in METRICS.items() if m.group == "execution")


def _close(a: float | None, b: float | None, rel: float, abs_: float = 1e-9) -> bool:
    if a is None or b is None:
        return a is b
    return math.isclose(a, b, rel_tol=rel, abs_tol=abs_)


# Not recomputed from the videos: a model's own diagnostics (unscored) and what the metrics registry says the
# evaluator does not compute (exec SR needs the simulator: `reexecute` below; SR and preference come from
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


def sim_split(local) -> bool:
    """Whether exec SR can be measured on ``local`` (a sim split H2R-Kitchen-v0 rebuilds)."""
    from h2r_bench.errors import EnvOptionError
    from h2r_bench.policy.execute import check_executable

    try:
        check_executable(str(local.root))
    except EnvOptionError:
        return False
    return True


def reexecute(sub: dict[str, Any], pred_dir: Path, local) -> dict[str, Any]:
    """Execute the predictions in the simulator (``h2r-bench execute``) and put the numbers into ``sub``'s metrics
    (per-clip rows; aggregates with the submission's bootstrap settings) in place of any submitted ones; the exec_sr
    record, with ``submitted_differed`` (per metric: clips, largest difference) where the submitted rows differ."""
    import json
    import tempfile

    from h2r_bench.policy.execute import ROWS_FILE, add_execution, clip_values, execute

    m = sub["metrics"]
    with tempfile.TemporaryDirectory(prefix="h2r-verify-") as tmp:
        summary = execute(pred_dir, str(local.root), Path(tmp), seed=m["bootstrap"]["seed"], progress=False)
        done = {r["clip_id"]: r for r in map(json.loads, (Path(tmp) / ROWS_FILE).read_text().splitlines())}
    rows = [done[row["clip_id"]] for row in m["per_clip"]]
    differed = {}
    for name, values in clip_values(rows).items():
        gaps = [abs(float(row[name]) - float(value)) for row, value in zip(m["per_clip"], values, strict=True)
                if name in row and not _close(row[name], float(value), ROW_REL_TOL, 1e-6)]
        if gaps:
            differed[name] = {"clips": len(gaps), "largest": max(gaps)}
    add_execution(m, rows, summary)
    record = {"executed": True, **{n: summary[n]["value"] for n in EXECUTION}, "estimator": summary["estimator"]}
    if differed:
        record["submitted_differed"] = differed
    return record


def _execution(sub: dict[str, Any], pred_dir: Path, local, execute: bool | None) -> tuple[dict[str, Any], list[str]]:
    """exec SR on the board's side: executed by verify on a sim split unless ``execute`` is False."""
    has_exec = any("exec_sr" in row for row in sub["metrics"]["per_clip"])
    if not sim_split(local):
        if execute:
            return {}, [f"--execute: exec SR is sim-only and {local.name} is not a sim split; leave --execute out"]
        return {"executed": False, "reason": f"{local.name} is not a sim split: no exec SR"}, []
    if execute is False:
        shown = "the submission's exec SR shows as self-reported" if has_exec else "exec SR shows as not executed"
        return {"executed": False, "reason": f"not executed (verify --no-execute): {shown}"}, []
    return reexecute(sub, pred_dir, local), []


def verify_submission(
    path: str | Path, pred_dir: str | Path, *, split: str | None = None, board_dir: str | Path | None = None,
    rerun: bool = False, execute: bool | None = None, device: str = "cpu", clip_weights: Path | None = None,
    dreamsim_weights: Path | None = None, name: str | None = None, model_args: dict[str, str] | None = None,
) -> tuple[dict[str, Any], dict[str, Any]]:
    """Recompute ``path`` from ``pred_dir``; return ``(submission, record fields)`` (``verified.make_record`` signs
    them, ``verified.write_record`` stores them on the board's side), or raise ``SubmissionError`` listing every
    difference. ``execute``: execute the predictions in the simulator (default: on sim splits); ``False``
    records that verify did not. ``name``: the method's name on the board, replacing the submission's (a second
    entry of one model needs its own). ``model_args``: the maintainer's own options for ``rerun`` (the only way a
    ``module:Class`` or a path reaches a rerun)."""
    from h2r_bench import __version__
    from h2r_bench.evaluate import EvalConfig, evaluate
    from h2r_bench.leaderboard.mode_check import load_run_record, mode_evidence
    from h2r_bench.leaderboard.rerun import check_cli_options, model_facts, plan_rerun, rerun_matches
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
    run_record, record_problem = load_run_record(pred_dir)
    cli_options = check_cli_options(run_record, model_args or {}) if rerun else {}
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
    problems += [record_problem] if record_problem else []
    evidence, mode_problems = mode_evidence(sub, pred_dir, local, facts.oracle, run_record)
    problems += mode_problems
    reran = False
    if rerun and not problems:  # never started when the recomputed numbers already disagree
        plan = plan_rerun(run_record, cli_options)
        if isinstance(plan, str):
            evidence.append(plan)
        else:
            line, rerun_problems = rerun_matches(plan, m["mode"], ids, pred_dir, local, device)
            problems += rerun_problems
            reran = not rerun_problems and line.startswith("rerun:")
            evidence += [line] if line else []
    exec_sr: dict[str, Any] = {}
    if not problems:
        exec_sr, exec_problems = _execution(sub, pred_dir, local, execute)
        problems += exec_problems
    if problems:
        raise SubmissionError(path, problems)
    fields = {
        "tool": TOOL, "h2r_bench": __version__, "verified_utc": datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "split": m["split"], "manifest_hash": m["manifest_hash"], "mode": {"claimed": m["mode"], "evidence": evidence},
        "model": model_facts(run_record, sub, reran), "numbers_sha256": record_digest(sub), "predictions": hashes,
        "exec_sr": exec_sr,
    }
    return sub, fields
