"""Raters' answer files: ``{"study", "rater", "answers": [{"item", "choice"}]}``, checked against the study.

Refused, with the file and the reason: not JSON (or NaN, duplicate keys, over 8 MiB), another study's
answers, unknown items, an item answered twice, a choice the item does not offer, two files from
one rater, and (unless allowed) a rater who left items unanswered.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from h2r_bench.errors import H2RError

MAX_BYTES = 8 << 20


class AnswersError(H2RError):
    def __init__(self, path: str | Path, reason: str):
        self.path, self.reason = Path(path), reason
        super().__init__(f"{path}: {reason}")


@dataclass(frozen=True)
class RaterAnswers:
    rater: str
    choices: dict[str, str]  # item -> choice
    source: Path


def _pairs(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    keys = [k for k, _ in pairs]
    dup = sorted({k for k in keys if keys.count(k) > 1})
    if dup:
        raise ValueError(f"duplicate key {dup[0]!r}")
    return dict(pairs)


def _no_constant(name: str):
    raise ValueError(f"{name} is not a JSON number")


def load_answers(path: str | Path, study: dict[str, Any]) -> RaterAnswers:
    """One rater's answers, checked against the public study (``study.json``'s content)."""
    path = Path(path)
    if not path.is_file():
        raise AnswersError(path, "no such file")
    if path.stat().st_size > MAX_BYTES:
        raise AnswersError(path, f"over {MAX_BYTES} bytes; an answers file is a few kB")
    try:
        data = json.loads(path.read_bytes(), object_pairs_hook=_pairs, parse_constant=_no_constant)
    except (ValueError, UnicodeDecodeError) as err:
        raise AnswersError(path, f"not valid JSON ({err})") from None
    if not isinstance(data, dict) or not {"study", "rater", "answers"} <= set(data):
        raise AnswersError(path, 'expected {"study", "rater", "answers": [{"item", "choice"}]} '
                           "(the file the study page exports)")
    if data["study"] != study["study"]:
        raise AnswersError(path, f"answers for study {str(data['study'])[:60]!r}, this is {study['study']!r}")
    rater = data["rater"]
    if not isinstance(rater, str) or not rater.strip() or len(rater) > 100:
        raise AnswersError(path, f"rater must be a non-empty name of at most 100 characters, got {str(rater)[:60]!r}")
    if not isinstance(data["answers"], list):
        raise AnswersError(path, "answers must be a list of {item, choice}")
    items = {it["item"]: it for it in study["items"]}
    choices: dict[str, str] = {}
    for i, ans in enumerate(data["answers"]):
        if not isinstance(ans, dict) or set(ans) != {"item", "choice"}:
            raise AnswersError(path, f"answers[{i}]: expected exactly {{item, choice}}, got {str(ans)[:80]}")
        item, choice = ans["item"], ans["choice"]
        if item not in items:
            raise AnswersError(path, f"answers[{i}]: unknown item {str(item)[:60]!r} (not in study {study['study']})")
        if item in choices:
            raise AnswersError(path, f"answers[{i}]: item {item} answered twice")
        allowed = study["choices"] if study["kind"] != "preference" else [c["id"] for c in items[item]["candidates"]]
        if choice not in allowed:
            raise AnswersError(path, f"answers[{i}]: choice {str(choice)[:60]!r} for {item} is none of "
                               f"{', '.join(allowed)}")
        choices[item] = choice
    return RaterAnswers(rater.strip(), choices, path)


def load_all(paths: list[str | Path], study: dict[str, Any], allow_incomplete: bool = False) -> list[RaterAnswers]:
    raters = [load_answers(p, study) for p in paths]
    seen: dict[str, Path] = {}
    for r in raters:
        if r.rater in seen:
            raise AnswersError(r.source, f"rater {r.rater!r} also answered in {seen[r.rater]}; one file per rater")
        seen[r.rater] = r.source
    if not raters:
        raise H2RError("give at least one answers file")
    total = len(study["items"])
    for r in raters:
        if len(r.choices) < total and not allow_incomplete:
            raise AnswersError(r.source, f"rater {r.rater!r} answered {len(r.choices)} of {total} items; "
                               "finish the study or pass --allow-incomplete")
    return raters
