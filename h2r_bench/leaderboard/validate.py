"""Check that a submission's numbers are what its per-clip rows say, on a split the board knows.

Cheap refusals come first (``cheap_problems``, before the schema and any bootstrap): the format
version, the manifest and clip ids, row and bootstrap counts, integers that must be integers, and
every text field (bounded length, no control, bidi or other format characters such as U+202E).

After the schema (``submission.load_submission``), ``check_submission`` recomputes:

* every per-clip aggregate: value = mean of the rows (relative tolerance 1e-6), ``n`` = rows, and
  ``ci95`` = ``h2r_bench.metrics.bootstrap.bootstrap_ci`` with the recorded bootstrap settings;
* ``num_clips`` = number of rows, clip ids unique and exactly the manifest's;
* ``manifest_hash`` known to the board and registered for the submission's split;
* set-level metrics (FVD, SR): the interval brackets the value, ``n`` fits the split; the
  informational ``fvd`` report and ``run`` record agree with the numbers;
* the clip protocol (frames, fps, size) is the benchmark's; PSNR rows do not exceed ``psnr_cap_db``;
  every per-clip value is in its metric's domain (exec SR exactly 0 or 100, counts whole; checked with the cheap
  refusals) and every floor inside its metric's range;
* per-clip ``embodiment`` = 100 x mean of the aggregate's listed ``components``;
* FVD and its bootstrap interval from the submission's I3D features against the manifest's reference
  features (``features``);
* SR, preference and human scores: refused unless a study scores file is attached
  (``check_study_claims`` / ``validate_study_scores``).

``submission_facts`` then reads what the data shows: an *oracle* (features equal to the reference, or
PSNR at its cap on every clip; whatever the submission says), and the tier: *verified* only when the
board holds a record of ``h2r-bench leaderboard verify`` for the entry that matches its numbers and is signed
with the maintainers' key (``leaderboard/verified/<entry>.json`` against ``leaderboard/signing-key.pub``, see
``verified`` and ``signing``), else *self-reported*; a ``verification`` block inside a submission gives no tier.
``baseline`` and ``privileged`` come from that record (the run record's model in the registry), not the claim.

    >>> validate_file("leaderboard/submissions/copy-human__sim-h2r__tiny__h2r.json")  # doctest: +SKIP
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from h2r_bench import safejson
from h2r_bench.errors import H2RError, SubmissionError
from h2r_bench.leaderboard.features import ORACLE_ATOL, decode_features
from h2r_bench.leaderboard.manifests import known_manifests
from h2r_bench.leaderboard.submission import FORMAT_VERSION, load_schema, schema_problems
from h2r_bench.metrics import METRICS  # the registry alone; it imports no torch

REL_TOL = 1e-6
ABS_TOL = 1e-12
ROW_METRICS = tuple(name for name, info in METRICS.items() if info.per_clip)
SET_METRICS = tuple(name for name, info in METRICS.items() if not info.per_clip)
_LIST_AT_MOST = 10
MAX_ROWS = 10_000
MAX_BOOTSTRAP = 10_000  # per-clip metrics: the cost is rows x samples, both bounded
MAX_FVD_BOOTSTRAP = 1_000
MAX_TEXT = 1_000  # characters of any one string (the features' base64 excepted)
MAX_RECORD_BYTES = 16_384  # free-form records: metrics.model, run, environment, embodiment_status, fvd
FVD_REL_TOL = 1e-3  # I3D features agree to float32 rounding across machines; FVD to about this
FVD_ABS_TOL = 1e-2
STUDY_CLAIMS = ("sr", "preference", "human_score")


@dataclass(frozen=True)
class Facts:
    """What a valid submission's data shows and what the board's own records say, whatever it says about itself."""

    oracle: bool
    tier: str  # "verified" (a signed, matching record in <board>/verified/, see ``verified``) or "self-reported"
    predictions: dict[str, str] | None = None  # the verified sha256 of each clip's prediction file
    exec_sr_verified: bool = False  # verify executed the predictions in the simulator itself
    baseline: bool = False  # a model shipped with h2r-bench, as verify saw it (the run record's model, the registry)
    privileged: bool = False  # read the split's labels: the verified record's model, or the submission's own claim
    unverified_because: str | None = None  # why a record on the board gives no tier (None: verified, or no record)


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
        if name != "fvd" and agg.get("n", 0) > m["num_clips"]:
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


def _check_domains(m: dict[str, Any], problems: list[str]) -> None:
    """Every per-clip value in its metric's domain (range; exec SR exactly 0 or 100; counts whole), and every floor
    within its metric's range (the registry's declarations). Defensive about types (runs before the schema)."""
    rows = m.get("per_clip") if isinstance(m.get("per_clip"), list) else []
    bad = 0
    for i, row in enumerate(rows):
        for name in ROW_METRICS:
            value = row.get(name) if isinstance(row, dict) else None
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                continue  # the schema names what is not a number
            why = METRICS[name].domain_problem(float(value))
            if why:
                bad += 1
                if bad <= _LIST_AT_MOST:
                    problems.append(f"metrics.per_clip[{i}].{name}: {why}")
    aggregates = m.get("aggregates") if isinstance(m.get("aggregates"), dict) else {}
    for name, agg in aggregates.items():
        floor = agg.get("floor") if isinstance(agg, dict) else None
        value = floor.get("value") if isinstance(floor, dict) else None
        info = METRICS.get(name)
        if info and isinstance(value, (int, float)) and not isinstance(value, bool) and not (
                math.isfinite(value) and info.lower <= value <= info.upper):
            problems.append(f"metrics.aggregates.{name}.floor.value: {value!r} is outside the metric's range "
                            f"[{info.lower:g}, {info.upper:g}]")


def _bad_text(text: str) -> str | None:
    from h2r_bench.text import bad_text  # the one text rule (names, pages, files, terminals)

    return bad_text(text, MAX_TEXT)


def _text_problems(tree: Any, path: str, problems: list[str]) -> None:
    if len(problems) >= _LIST_AT_MOST:
        return
    if isinstance(tree, str):
        why = _bad_text(tree)
        if why:
            problems.append(f"{path or '(top level)'}: {why}")
    elif isinstance(tree, dict):
        for key, value in tree.items():
            sub = safejson.join_path(path, key) if isinstance(key, str) else path
            why = _bad_text(key) if isinstance(key, str) else None
            if why:
                problems.append(f"{sub}: the key {why}")
            if sub != "features.data":
                _text_problems(value, sub, problems)
    elif isinstance(tree, list):
        for i, value in enumerate(tree):
            _text_problems(value, safejson.join_path(path, i), problems)


def _is_int(x: Any) -> bool:
    return type(x) is int


def cheap_problems(sub: Any, manifests: dict[str, dict]) -> list[str]:
    """What can be refused before the schema and any bootstrap: format version, sizes, integers, the
    manifest and clip ids, text, per-clip values outside their metric's domain. Defensive about types (runs on
    unchecked input)."""
    if not isinstance(sub, dict) or not isinstance(sub.get("metrics"), dict):
        return []  # the schema names what is missing
    problems: list[str] = []
    if sub.get("format_version") != FORMAT_VERSION:
        problems.append(f"format_version: {sub.get('format_version')!r}, expected {FORMAT_VERSION}; submissions now carry "
                        "the motion and trajectory metrics: regenerate with `h2r-bench run` (or `h2r-bench eval`)")
        return problems
    _text_problems(sub, "", problems)
    m = sub["metrics"]
    rows = m.get("per_clip")
    if not _is_int(m.get("num_clips")):
        problems.append(f"metrics.num_clips: {m.get('num_clips')!r} is not an integer")
    if not isinstance(rows, list) or len(rows) > MAX_ROWS:
        problems.append(f"metrics.per_clip: must be a list of at most {MAX_ROWS} rows"
                        + (f", got {len(rows)}" if isinstance(rows, list) else ""))
        return problems
    for name in ("model", "run", "environment", "embodiment_status", "fvd"):
        if name in m and len(json.dumps(m[name], default=str)) > MAX_RECORD_BYTES:
            problems.append(f"metrics.{name}: more than {MAX_RECORD_BYTES} bytes of free-form record")
    boot = m.get("bootstrap") if isinstance(m.get("bootstrap"), dict) else {}
    for key, cap in (("num_samples", MAX_BOOTSTRAP), ("fvd_num_samples", MAX_FVD_BOOTSTRAP), ("seed", 2**32 - 1)):
        if key in boot and not (_is_int(boot[key]) and 0 <= boot[key] <= cap):
            problems.append(f"metrics.bootstrap.{key}: {boot[key]!r} is not an integer in [0, {cap}]")
    entry = manifests.get(m.get("manifest_hash"))
    if entry is None:
        known = ", ".join(f"{v['split']} ({k[:15]}...)" for k, v in sorted(manifests.items())) or "none"
        problems.append(f"metrics.manifest_hash: {str(m.get('manifest_hash'))[:80]} is not a known split manifest "
                        f"(known: {known}); evaluate on a registered split or register it with "
                        "`h2r-bench leaderboard add-manifest`")
        return problems
    if m.get("split") != entry["split"]:
        problems.append(f"metrics.split: {str(m.get('split'))[:100]!r} but manifest {m['manifest_hash'][:15]}... is "
                        f"split {entry['split']!r}")
    ids = [r.get("clip_id") if isinstance(r, dict) else None for r in rows]
    seen: dict[Any, int] = {}
    for i, cid in enumerate(ids):
        if not isinstance(cid, str):
            problems.append(f"metrics.per_clip[{i}].clip_id: missing or not a string")
        elif cid in seen:
            problems.append(f"metrics.per_clip[{i}].clip_id: duplicate clip id {cid[:80]!r} (also at per_clip[{seen[cid]}])")
        else:
            seen[cid] = i
        if len(problems) >= _LIST_AT_MOST:
            return problems
    wanted = set(entry["clip_ids"])
    missing = [c for c in entry["clip_ids"] if c not in seen]
    extra = [c[:80] for c in seen if c not in wanted]
    if missing:
        problems.append(f"metrics.per_clip: {len(missing)} clip ids of split {entry['split']} missing: {_ids(missing)}")
    if extra:
        problems.append(f"metrics.per_clip: {len(extra)} clip ids not in split {entry['split']}: {_ids(extra)}")
    _check_domains(m, problems)
    return problems


def _aggregate_integers(m: dict[str, Any], problems: list[str]) -> None:
    for name, agg in m["aggregates"].items():
        if agg and "n" in agg and not _is_int(agg["n"]):
            problems.append(f"metrics.aggregates.{name}.n: {agg['n']!r} is not an integer")
    for key, value in m["protocol"].items():
        if not _is_int(value):
            problems.append(f"metrics.protocol.{key}: {value!r} is not an integer")


def check_study_claims(sub: dict[str, Any]) -> list[str]:
    """SR, preference and human embodiment scores come only from an expert study: refused unless
    ``sub["study"]`` holds a study scores file that ``validate_study_scores`` accepts."""
    m = sub["metrics"]
    claims = [f"metrics.aggregates.{name}" for name in STUDY_CLAIMS
              if (m["aggregates"].get(name) or {}).get("value") is not None]
    if any("human_score" in row for row in m["per_clip"]):
        claims.append("metrics.per_clip[].human_score")
    if "human_score" in ((m["aggregates"].get("embodiment") or {}).get("components") or []):
        claims.append("metrics.aggregates.embodiment.components (human_score)")
    if not claims:
        return []
    study = sub.get("study")
    if study is None:
        return [f"{c}: claimed, but no study scores file is attached (submission.study); SR, preference and human "
                "scores come only from an expert study (`h2r-bench study`), never from the submitter" for c in claims]
    return validate_study_scores(study, m)


def validate_study_scores(study: dict[str, Any], metrics: dict[str, Any]) -> list[str]:
    """Problems with an attached study scores file against the metrics it supports (empty when it checks out).

    The file format and its checker belong to the study tools (``h2r_bench.study.scores``).
    """
    from h2r_bench.study.scores import check_submission_scores

    return list(check_submission_scores(study, metrics))


def _ordered_reference(entry: dict, ids: list[str]) -> np.ndarray | None:
    ref, problems = decode_features(entry.get("features"), len(entry["clip_ids"]), "manifest.features")
    if ref is None:
        return None
    where = {c: i for i, c in enumerate(entry["clip_ids"])}
    return ref[[where[c] for c in ids]]


def _check_fvd(sub: dict[str, Any], entry: dict, problems: list[str]) -> None:
    """FVD and its interval recomputed from the features: the submission's against the board's reference."""
    from h2r_bench.metrics.frechet import fvd_report  # numpy/scipy only: validating imports no torch

    m = sub["metrics"]
    ids = [row["clip_id"] for row in m["per_clip"]]
    fake, errs = decode_features(sub.get("features"), len(ids), "features")
    problems += errs
    real = _ordered_reference(entry, ids)
    if real is None:
        problems.append(f"metrics.manifest_hash: the board holds no reference features for split {entry['split']}, so "
                        "no FVD on it can be checked; register it with `h2r-bench leaderboard add-manifest --split`")
    if fake is None or real is None:
        return
    boot = m["bootstrap"]
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        report = fvd_report(real, fake, num_bootstrap=boot.get("fvd_num_samples", 200), seed=boot["seed"],
                            level=boot["level"])
    agg = m["aggregates"]["fvd"]
    if agg.get("value") is None:
        problems.append(f"metrics.aggregates.fvd.value: null, but the features give FVD {_fmt(report.value)}")
        return

    def close(a: float, b: float) -> bool:
        return math.isclose(a, b, rel_tol=FVD_REL_TOL, abs_tol=FVD_ABS_TOL)

    if not close(agg["value"], report.value):
        problems.append(f"metrics.aggregates.fvd.value: {_fmt(agg['value'])}, but the submission's features against "
                        f"the split's reference features give {_fmt(report.value)}")
    ci = agg.get("ci95")
    if report.ci_low is not None and (ci is None or not (close(ci[0], report.ci_low) and close(ci[1], report.ci_high))):
        problems.append(f"metrics.aggregates.fvd.ci95: {ci}, but the bootstrap of the features gives "
                        f"[{_fmt(report.ci_low)}, {_fmt(report.ci_high)}]")


def numbers_digest(sub: dict[str, Any]) -> str:
    """sha256 of the metrics and features (canonical JSON): what ``verify`` saw and binds itself to."""
    text = json.dumps({"metrics": sub["metrics"], "features": sub["features"]}, sort_keys=True,
                      separators=(",", ":"), ensure_ascii=False, allow_nan=False)
    return "sha256:" + hashlib.sha256(text.encode()).hexdigest()


def _check_verification(sub: dict[str, Any], problems: list[str]) -> None:
    v = sub.get("verification")
    if v is None:
        return
    if v["numbers_sha256"] != numbers_digest(sub):
        problems.append("verification.numbers_sha256: the metrics or features changed after `h2r-bench leaderboard "
                        "verify` recomputed them; verify again or drop the verification record")
    ids = {row["clip_id"] for row in sub["metrics"]["per_clip"]}
    if set(v["predictions"]) != ids:
        problems.append("verification.predictions: does not list exactly the submission's clip ids")
    if v["mode"]["claimed"] != sub["metrics"]["mode"]:
        problems.append(f"verification.mode.claimed: {v['mode']['claimed']!r} but metrics.mode is {sub['metrics']['mode']!r}")


def submission_facts(sub: dict[str, Any], manifests: dict[str, dict], record: dict[str, Any] | None = None,
                     public_key=None, entry: str | Path = "") -> Facts:
    """Oracle (from the data) and tier (from the board's verification ``record`` of the file ``entry``, signed and
    checked against the board's ``public_key``; never from the submission's own ``verification`` block) of a
    submission that ``check_submission`` accepted."""
    from h2r_bench.leaderboard import verified

    m = sub["metrics"]
    rows = m["per_clip"]
    capped = bool(rows) and all(row.get("psnr") is not None and row["psnr"] >= m["psnr_cap_db"] for row in rows)
    ids = [row["clip_id"] for row in rows]
    fake, _ = decode_features(sub.get("features"), len(ids), "features")
    real = _ordered_reference(manifests[m["manifest_hash"]], ids)
    equal = fake is not None and real is not None and bool(np.allclose(fake, real, rtol=0, atol=ORACLE_ATOL))
    claimed_privileged = m["model"].get("privileged") is True  # a claim against oneself stands
    why = verified.record_problem(record, sub, public_key, entry)
    if why:
        return Facts(oracle=capped or equal, tier="self-reported", privileged=claimed_privileged,
                     unverified_because=why if record is not None else None)
    model = verified.model_facts(record)
    return Facts(oracle=capped or equal, tier="verified", predictions=dict(record["predictions"]),
                 exec_sr_verified=verified.exec_sr_verified(record), baseline=model["baseline"],
                 privileged=model["privileged"] or claimed_privileged)


def check_submission(sub: dict[str, Any], manifests: dict[str, dict]) -> list[str]:
    """Problems with the numbers of a schema-valid submission (empty when it checks out).

    ``manifests`` is ``known_manifests(board_dir)``: ``{manifest_hash: {"split", "clip_ids"}}``.
    """
    m = sub["metrics"]
    problems: list[str] = cheap_problems(sub, manifests)
    if problems:
        return problems
    _aggregate_integers(m, problems)
    _check_clip_ids(m, manifests, problems)
    _check_protocol(m, problems)
    problems += check_study_claims(sub)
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
    if not problems:  # the costly recomputation only for what is otherwise consistent
        _check_fvd(sub, manifests[m["manifest_hash"]], problems)
        _check_verification(sub, problems)
    return problems


def validate_file(
    path: str | Path, *, board_dir: str | Path | None = None, manifests: dict[str, dict] | None = None
) -> dict[str, Any]:
    """Load, check (cheap refusals, schema, numbers) one submission; return it or raise ``SubmissionError``."""
    return validate_entry(path, board_dir=board_dir, manifests=manifests)[0]


def validate_entry(
    path: str | Path, *, board_dir: str | Path | None = None, manifests: dict[str, dict] | None = None
) -> tuple[dict[str, Any], Facts]:
    """`validate_file` plus what the data shows (`Facts`: oracle, tier)."""
    try:
        sub = safejson.load_path(path)  # the file's own limits first: nothing else is read for an oversized one
    except safejson.JSONProblems as err:
        raise SubmissionError(path, err.problems) from None
    except OSError as err:
        raise SubmissionError(path, [f"(file): cannot read: {err.strerror}"]) from None
    manifests = known_manifests(board_dir) if manifests is None else manifests
    problems = cheap_problems(sub, manifests)  # before the schema and any bootstrap
    if problems:
        raise SubmissionError(path, problems)
    problems = schema_problems(sub, load_schema(board_dir))
    if problems:
        raise SubmissionError(path, problems)
    problems = check_submission(sub, manifests)
    if problems:
        raise SubmissionError(path, problems)
    from h2r_bench.leaderboard.verified import load_record

    record = load_record(board_dir, path)
    return sub, submission_facts(sub, manifests, record, board_public_key(board_dir) if record else None, path)


def board_public_key(board_dir: str | Path | None):
    """The board's committed public signing key, or None when it has none (then no record verifies)."""
    from h2r_bench.errors import SigningKeyError
    from h2r_bench.leaderboard.manifests import default_board_dir
    from h2r_bench.leaderboard.signing import load_public_key

    try:
        return load_public_key(board_dir or default_board_dir())
    except SigningKeyError:
        return None
