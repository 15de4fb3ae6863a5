"""Check that a submission's numbers are what its per-clip rows say, on a split the board knows.

After the schema (``submission.load_submission``), ``check_submission`` recomputes:

* every per-clip aggregate: value = mean of the rows (relative tolerance 1e-6), ``n`` = rows, and
  ``ci95`` = ``h2r_bench.metrics.bootstrap.bootstrap_ci`` with the recorded bootstrap settings;
* ``num_clips`` = number of rows, clip ids unique and exactly the manifest's;
* ``manifest_hash`` known to the board and registered for the submission's split;
* set-level metrics (FVD, SR): the interval brackets the value, ``n`` fits the split; the
  informational ``fvd`` report and ``run`` record agree with the numbers;
* the clip protocol (frames, fps, size) is the benchmark's; PSNR rows do not exceed ``psnr_cap_db``;
* per-clip ``embodiment`` = 100 x mean of the aggregate's listed ``components``.

    >>> validate_file("leaderboard/submissions/copy-human__sim-h2r__tiny__h2r.json")  # doctest: +SKIP
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from h2r_bench.errors import H2RError, SubmissionError
from h2r_bench.leaderboard.manifests import known_manifests
from h2r_bench.leaderboard.submission import load_submission
from h2r_bench.metrics import METRICS  # the registry alone; it imports no torch

REL_TOL = 1e-6
ABS_TOL = 1e-12
ROW_METRICS = tuple(name for name, info in METRICS.items() if info.per_clip)
SET_METRICS = ("fvd", "sr")
_LIST_AT_MOST = 10


def _fmt(x: float) -> str:
    return f"{x:.8g}"


def _ids(ids: list[str]) -> str:
    shown = ", ".join(repr(i) for i in ids[:_LIST_AT_MOST])
    more = f" and {len(ids) - _LIST_AT_MOST} more" if len(ids) > _LIST_AT_MOST else ""
    return f"[{shown}{more}]"


def _close(a: float, b: float) -> bool:
    return math.isclose(a, b, rel_tol=REL_TOL, abs_tol=ABS_TOL)


def _bootstrap_ci():
    try:
        from h2r_bench.metrics.bootstrap import bootstrap_ci
    except ImportError as err:
        raise H2RError(
            f"cannot check confidence intervals: h2r_bench.metrics.bootstrap.bootstrap_ci is not importable ({err})"
        ) from None
    return bootstrap_ci


def _check_clip_ids(m: dict[str, Any], manifests: dict[str, dict], problems: list[str]) -> None:
    ids = [row["clip_id"] for row in m["per_clip"]]
    seen: dict[str, int] = {}
    for i, cid in enumerate(ids):
        if cid in seen:
            problems.append(f"metrics.per_clip[{i}].clip_id: duplicate clip id {cid!r} (also at per_clip[{seen[cid]}])")
        else:
            seen[cid] = i
    if m["num_clips"] != len(ids):
        problems.append(f"metrics.num_clips: {m['num_clips']} but per_clip has {len(ids)} rows")
    digest = m["manifest_hash"]
    entry = manifests.get(digest)
    if entry is None:
        known = ", ".join(f"{v['split']} ({k[:15]}...)" for k, v in sorted(manifests.items())) or "none"
        problems.append(
            f"metrics.manifest_hash: {digest} is not a known split manifest (known: {known}); "
            "evaluate on a registered split or register it with `h2r-bench leaderboard add-manifest`"
        )
        return
    if m["split"] != entry["split"]:
        problems.append(f"metrics.split: {m['split']!r} but manifest {digest[:15]}... is split {entry['split']!r}")
    expected = entry["clip_ids"]
    missing = [c for c in expected if c not in seen]
    wanted = set(expected)
    extra = [c for c in seen if c not in wanted]
    if missing:
        problems.append(f"metrics.per_clip: {len(missing)} clip ids of split {entry['split']} missing: {_ids(missing)}")
    if extra:
        problems.append(f"metrics.per_clip: {len(extra)} clip ids not in split {entry['split']}: {_ids(extra)}")


def _check_protocol(m: dict[str, Any], problems: list[str]) -> None:
    from h2r_bench.protocol import PROTOCOL

    for key, want in PROTOCOL.to_dict().items():
        got = m["protocol"][key]
        if got != want:
            problems.append(f"metrics.protocol.{key}: {got} but the benchmark protocol has {want}")


def _row_metric_values(m: dict[str, Any], problems: list[str]) -> dict[str, np.ndarray | None]:
    """Per-clip metric columns present in every row; a column present in only some rows is reported
    and mapped to None."""
    rows = m["per_clip"]
    columns: dict[str, np.ndarray | None] = {}
    for name in ROW_METRICS:
        lacking = [i for i, row in enumerate(rows) if name not in row]
        if len(lacking) == len(rows):
            continue
        if lacking:
            where = ", ".join(f"per_clip[{i}]" for i in lacking[:_LIST_AT_MOST])
            problems.append(f"metrics.per_clip[{lacking[0]}].{name}: missing in {len(lacking)} rows ({where}); "
                            "every row carries the same metrics")
            columns[name] = None
            continue
        columns[name] = np.array([row[name] for row in rows], dtype=np.float64)
    return columns


def _check_row_aggregates(m: dict[str, Any], columns: dict[str, np.ndarray], problems: list[str]) -> None:
    boot = m["bootstrap"]
    bootstrap_ci = None
    for name in ROW_METRICS:
        agg = m["aggregates"].get(name)
        field = f"metrics.aggregates.{name}"
        if name in columns and columns[name] is None:  # partly present: reported already
            continue
        values = columns.get(name)
        if agg is None:  # component columns (clip_similarity, ...) need no aggregate of their own
            continue
        if agg["value"] is None:
            if values is not None:
                problems.append(f"{field}.value: null but every per_clip row has {name} "
                                f"(the mean is {_fmt(float(values.mean()))})")
            continue
        if values is None:
            problems.append(f"{field}.value: {_fmt(agg['value'])} but no per_clip row has {name}")
            continue
        mean = float(values.mean())
        if not _close(agg["value"], mean):
            problems.append(
                f"{field}.value: {_fmt(agg['value'])} does not match the mean of per_clip {name} ({_fmt(mean)})")
        if agg["n"] != len(values):
            problems.append(f"{field}.n: {agg['n']} but per_clip has {len(values)} rows with {name}")
        bootstrap_ci = bootstrap_ci or _bootstrap_ci()
        lo, hi = (float(x) for x in bootstrap_ci(
            values, num_samples=boot["num_samples"], seed=boot["seed"], level=boot["level"]))
        if agg["ci95"] is None:
            problems.append(f"{field}.ci95: null, but a per-clip metric always has a bootstrap interval")
            continue
        got_lo, got_hi = agg["ci95"]
        if not (_close(got_lo, lo) and _close(got_hi, hi)):
            problems.append(
                f"{field}.ci95: [{_fmt(got_lo)}, {_fmt(got_hi)}] does not match the bootstrap interval of per_clip "
                f"{name} ([{_fmt(lo)}, {_fmt(hi)}] with num_samples={boot['num_samples']}, seed={boot['seed']}, "
                f"level={boot['level']})"
            )


def _check_set_aggregates(m: dict[str, Any], problems: list[str]) -> None:
    for name in SET_METRICS:
        agg = m["aggregates"].get(name)
        if agg is None or agg["value"] is None:
            continue
        field = f"metrics.aggregates.{name}"
        if agg["ci95"] is not None:
            lo, hi = agg["ci95"]
            if not lo <= agg["value"] <= hi:
                problems.append(
                    f"{field}.ci95: [{_fmt(lo)}, {_fmt(hi)}] does not bracket the value {_fmt(agg['value'])}")
        if name == "fvd" and agg["n"] != m["num_clips"]:
            problems.append(f"{field}.n: {agg['n']} but the submission has {m['num_clips']} clips")
        if name == "sr" and agg["n"] > m["num_clips"]:
            problems.append(f"{field}.n: {agg['n']} is more than the {m['num_clips']} clips of the submission")


def _check_records(m: dict[str, Any], problems: list[str]) -> None:
    """The informational ``fvd`` report and ``run`` record, where present, agree with the numbers."""
    fvd, report = m["aggregates"].get("fvd") or {}, m.get("fvd") or {}
    ci = fvd.get("ci95") or [None, None]
    for key, want in (("value", fvd.get("value")), ("ci_low", ci[0]), ("ci_high", ci[1])):
        got = report.get(key)
        if key in report and not (got == want or (isinstance(got, (int, float)) and isinstance(want, (int, float))
                                                  and _close(got, want))):
            problems.append(f"metrics.fvd.{key}: {got!r} but aggregates.fvd says {want!r}")
    run = m.get("run") or {}
    for key in ("split", "manifest_hash", "mode"):
        if key in run and run[key] != m[key]:
            problems.append(f"metrics.run.{key}: {run[key]!r} but metrics.{key} is {m[key]!r}")


def _check_rows(m: dict[str, Any], columns: dict[str, np.ndarray], problems: list[str]) -> None:
    cap = m["psnr_cap_db"]
    if "psnr" in columns:
        over = np.flatnonzero(columns["psnr"] > cap)
        for i in over[:_LIST_AT_MOST]:
            problems.append(
                f"metrics.per_clip[{i}].psnr: {_fmt(columns['psnr'][i])} is above psnr_cap_db ({_fmt(cap)})")
    emb = m["aggregates"].get("embodiment")
    components = (emb or {}).get("components")
    if not components or "embodiment" not in columns:
        return
    absent = [c for c in components if c not in columns]
    if absent:
        problems.append(f"metrics.aggregates.embodiment.components: lists {absent} but per_clip rows do not carry them")
        return
    expected = 100.0 * np.mean(np.stack([columns[c] for c in components]), axis=0)
    bad = [i for i, (got, want) in enumerate(zip(columns["embodiment"], expected)) if not _close(got, want)]
    for i in bad[:_LIST_AT_MOST]:
        problems.append(f"metrics.per_clip[{i}].embodiment: {_fmt(columns['embodiment'][i])} is not 100 x the mean "
                        f"of {', '.join(components)} ({_fmt(expected[i])})")


def check_submission(sub: dict[str, Any], manifests: dict[str, dict]) -> list[str]:
    """Problems with the numbers of a schema-valid submission (empty when it checks out).

    ``manifests`` is ``known_manifests(board_dir)``: ``{manifest_hash: {"split", "clip_ids"}}``.
    """
    m = sub["metrics"]
    problems: list[str] = []
    _check_clip_ids(m, manifests, problems)
    _check_protocol(m, problems)
    columns = _row_metric_values(m, problems)
    complete = {k: v for k, v in columns.items() if v is not None}
    _check_row_aggregates(m, columns, problems)
    _check_set_aggregates(m, problems)
    _check_records(m, problems)
    _check_rows(m, complete, problems)
    for name, agg in m["aggregates"].items():
        if agg and agg.get("ci95") and agg["ci95"][0] > agg["ci95"][1]:
            problems.append(f"metrics.aggregates.{name}.ci95: lower bound {_fmt(agg['ci95'][0])} is above "
                            f"the upper bound {_fmt(agg['ci95'][1])}")
    return problems


def validate_file(
    path: str | Path, *, board_dir: str | Path | None = None, manifests: dict[str, dict] | None = None
) -> dict[str, Any]:
    """Load, schema-check and number-check one submission; return it or raise ``SubmissionError``."""
    sub = load_submission(path, board_dir=board_dir)
    problems = check_submission(sub, known_manifests(board_dir) if manifests is None else manifests)
    if problems:
        raise SubmissionError(path, problems)
    return sub
