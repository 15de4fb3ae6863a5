"""``submission.json``: the evaluator's ``metrics.json`` wrapped with a description of the method.

    {"format": "h2r-bench.submission", "format_version": 3,
     "method": {"name": str, "description": str, "url": str | null, "authors": [str] | null, "baseline": bool,
                "paper": str | null, "params": str | null, "notes": str | null},   # the last three optional
     "metrics": <metrics.json object>,
     "features": <each clip's I3D features, see ``features``>,
     "study": null | <an expert study's scores file: the only source of SR, preference, human scores>,
     "verification": null | <written by ``h2r-bench leaderboard verify``>}

``write_submission`` / ``load_submission`` are a matched pair; ``load_submission`` parses with the
limits of ``safejson`` and checks the JSON Schema in ``leaderboard/submission.schema.json``. The
numbers themselves (aggregates, manifest, clip ids) are checked by ``validate.check_submission``.
"""

from __future__ import annotations

import json
from functools import lru_cache
from pathlib import Path
from typing import Any

from h2r_bench import safejson
from h2r_bench.atomic import write_json_atomic
from h2r_bench.errors import SubmissionError
from h2r_bench.leaderboard.manifests import SCHEMA_FILE, resolve_board

FORMAT = "h2r-bench.submission"
FORMAT_VERSION = 3  # 2: each clip's I3D features, study attach point, verification record; 3: metrics v2 (motion, trajectory)
METRICS_FORMAT = "h2r-bench.metrics"
MAX_PROBLEMS = 50

_METHOD_DEFAULTS = {"description": "", "url": None, "authors": None, "baseline": False, "paper": None, "params": None,
                    "notes": None}


def make_submission(metrics: dict[str, Any], method: dict[str, Any], features=None) -> dict[str, Any]:
    """Wrap a ``metrics.json`` object; ``method`` needs ``name``, the other fields default
    (description "", baseline False, url / authors / paper / params / notes None). ``features``: the generated clips' I3D
    features (N, 400) in ``per_clip`` order; default: the evaluator's ``metrics["_features"]["generated"]``."""
    from h2r_bench.leaderboard.features import encode_features
    from h2r_bench.study.scores import submission_study

    if not isinstance(metrics, dict) or metrics.get("format") != METRICS_FORMAT:
        got = metrics.get("format") if isinstance(metrics, dict) else type(metrics).__name__
        raise SubmissionError("(metrics)", [f"metrics.format: {got!r}, expected {METRICS_FORMAT!r}"])
    unknown = sorted(set(method) - {"name", *_METHOD_DEFAULTS})
    if unknown or not method.get("name"):
        problems = [f"method.{k}: unexpected field" for k in unknown]
        if not method.get("name"):
            problems.append("method.name: missing required field")
        raise SubmissionError("(method)", problems)
    if features is None:
        features = (metrics.get("_features") or {}).get("generated")
    if features is None:
        raise SubmissionError("(metrics)", ["features: the evaluator's per-clip I3D features are missing "
                                            "(metrics['_features']); pass features= explicitly"])
    return {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "method": {"name": method["name"], **{k: method.get(k, v) for k, v in _METHOD_DEFAULTS.items()}},
        "metrics": {k: v for k, v in metrics.items() if not k.startswith("_")},
        "features": features if isinstance(features, dict) else encode_features(features),
        "study": submission_study(metrics),
        "verification": None,
    }


def write_submission(sub: dict[str, Any], path: str | Path) -> Path:
    """Write ``sub`` as JSON atomically (temporary file + rename); NaN/Infinity are refused."""
    try:
        write_json_atomic(path, sub)
    except ValueError as err:  # allow_nan=False
        raise SubmissionError(path, [f"(submission): {err}; write null with a reason instead"]) from None
    return Path(path)


@lru_cache(maxsize=4)
def _schema_at(path: Path) -> dict[str, Any]:
    with open(path, encoding="utf-8") as f:
        return json.load(f)


def load_schema(board_dir: str | Path | None = None) -> dict[str, Any]:
    """The submission JSON Schema from ``<board_dir>/submission.schema.json``."""
    path = Path(board_dir or resolve_board(None, writes=False)) / SCHEMA_FILE
    if not path.is_file():
        raise SubmissionError(path, [f"schema file missing; it ships in the repository's leaderboard/{SCHEMA_FILE}"])
    return _schema_at(path.resolve())


def _shorten(text: str, limit: int = 240) -> str:
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _path_of(error) -> str:
    path = ""
    for key in error.absolute_path:
        path = safejson.join_path(path, key)
    return path or "(top level)"


def _describe(error) -> list[str]:
    """Readable problems for one jsonschema error, each starting with the field's path."""
    from jsonschema.exceptions import best_match

    if error.context:  # anyOf / oneOf: explain the closest branch, not one of a type the value isn't
        branches: dict[object, list] = {}
        for sub in error.context:
            branches.setdefault(sub.schema_path[0] if sub.schema_path else None, []).append(sub)
        typed = [errs for errs in branches.values()
                 if not any(e.validator == "type" and not e.relative_path for e in errs)]
        candidates = [e for errs in typed for e in errs] or list(error.context)
        return _describe(best_match(candidates))
    path = _path_of(error)
    inst = error.instance
    if error.validator == "required":
        field = error.message.split("'")[1] if error.message.count("'") >= 2 else "?"
        return [f"{safejson.join_path('' if path == '(top level)' else path, field)}: missing required field"]
    if error.validator == "additionalProperties" and isinstance(inst, dict):
        allowed = set(error.schema.get("properties", {}))
        base = "" if path == "(top level)" else path
        return [
            f"{safejson.join_path(base, k)}: unexpected field (allowed here: {', '.join(sorted(allowed)) or 'none'})"
            for k in sorted(set(inst) - allowed)
        ] or [f"{path}: {_shorten(error.message)}"]
    if error.validator == "const":
        return [f"{path}: {_shorten(repr(inst))} must be {error.validator_value!r}"]
    if error.validator == "type":
        shown = "a JSON object" if isinstance(inst, dict) else "a JSON array" if isinstance(inst, list) else (
            f"{_shorten(repr(inst))} is a {type(inst).__name__}")
        return [f"{path}: {shown}, expected {error.validator_value}"]
    return [f"{path}: {_shorten(error.message)}"]


def schema_problems(sub: Any, schema: dict[str, Any]) -> list[str]:
    """Every schema violation of ``sub``, one line each, naming the field."""
    from jsonschema import Draft202012Validator

    errors = []
    for err in Draft202012Validator(schema).iter_errors(sub):  # lazily: stop once there are enough
        if len(errors) == MAX_PROBLEMS:
            break
        errors.append(err)
    else:
        err = None
    problems: list[str] = []
    for e in sorted(errors, key=lambda e: [str(p) for p in e.absolute_path]):
        problems += [line for line in _describe(e) if line not in problems]
    if err is not None:
        problems.append(f"... and more schema problems (the first {MAX_PROBLEMS} are listed)")
    return problems


def load_submission(path: str | Path, *, board_dir: str | Path | None = None) -> dict[str, Any]:
    """Parse ``path`` (size/depth/NaN/duplicate-key limits) and check it against the schema.

    Raises ``SubmissionError`` listing every problem. Does not check the numbers; see ``validate``.
    """
    try:
        sub = safejson.load_path(path)
    except safejson.JSONProblems as err:
        raise SubmissionError(path, err.problems) from None
    except OSError as err:
        raise SubmissionError(path, [f"(file): cannot read: {err.strerror}"]) from None
    problems = schema_problems(sub, load_schema(board_dir))
    if problems:
        raise SubmissionError(path, problems)
    return sub
