"""Raters' answer files: ``{"study", "rater", "answers": [{"item", "choice"}]}``, checked against the study.

Refused, with the file and the reason: not JSON (or NaN, duplicate keys, too deep, over 8 MiB),
another study's answers, a rater name that ``h2r_bench.text.check_name`` refuses (HTML, control or
bidi characters), unknown items, ids that are not strings, an item answered twice, a choice the item
does not offer, two files from one rater (names compared by ``text.name_key``: ``Ana``, ``ana`` and
Cyrillic ``аna`` are one rater), and (unless allowed) a rater who left items unanswered.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from h2r_bench.errors import ArgumentError, H2RError
from h2r_bench.text import check_name, name_key, printable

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


def load_answers(path: str | Path, study: dict[str, Any]) -> RaterAnswers:
    """One rater's answers, checked against the public study (``study.json``'s content)."""
    from h2r_bench import safejson

    path = Path(path)
    if not path.is_file():
        raise AnswersError(path, "no such file")
    if path.stat().st_size > MAX_BYTES:
        raise AnswersError(path, f"over {MAX_BYTES} bytes; an answers file is a few kB")
    try:  # bounded depth and size, no NaN, no duplicate keys
        data = safejson.loads(safejson.read_capped(path, MAX_BYTES))
    except (safejson.JSONProblems, OSError) as err:
        raise AnswersError(path, f"not valid JSON ({printable(err, 200)})") from None
    if not isinstance(data, dict) or not {"study", "rater", "answers"} <= set(data):
        raise AnswersError(path, 'expected {"study", "rater", "answers": [{"item", "choice"}]} '
                           "(the file the study page exports)")
    if data["study"] != study["study"]:
        raise AnswersError(path, f"answers for study {printable(repr(data['study']), 60)}, this is {study['study']!r}")
    try:
        rater = check_name(data["rater"], "rater")
    except ArgumentError as err:
        raise AnswersError(path, str(err)) from None
    if not isinstance(data["answers"], list):
        raise AnswersError(path, "answers must be a list of {item, choice}")
    items = {it["item"]: it for it in study["items"]}
    choices: dict[str, str] = {}
    for i, ans in enumerate(data["answers"]):
        if not isinstance(ans, dict) or set(ans) != {"item", "choice"}:
            raise AnswersError(path, f"answers[{i}]: expected exactly {{item, choice}}, got {printable(ans, 80)}")
        item, choice = ans["item"], ans["choice"]
        if not isinstance(item, str) or not isinstance(choice, str):
            raise AnswersError(path, f"answers[{i}]: item and choice must be strings, got "
                               f"{printable(repr(item), 40)} / {printable(repr(choice), 40)}")
        if item not in items:
            raise AnswersError(path, f"answers[{i}]: unknown item {printable(repr(item), 60)} (not in study {study['study']})")
        if item in choices:
            raise AnswersError(path, f"answers[{i}]: item {item} answered twice")
        allowed = study["choices"] if study["kind"] != "preference" else [c["id"] for c in items[item]["candidates"]]
        if choice not in allowed:
            raise AnswersError(path, f"answers[{i}]: choice {printable(repr(choice), 60)} for {item} is none of "
                               f"{', '.join(allowed)}")
        choices[item] = choice
    return RaterAnswers(rater.strip(), choices, path)


def load_all(paths: list[str | Path], study: dict[str, Any], allow_incomplete: bool = False) -> list[RaterAnswers]:
    raters = [load_answers(p, study) for p in paths]
    seen: dict[str, RaterAnswers] = {}
    for r in raters:  # one person, however the name is spelt (case, zero-width characters, look-alike letters)
        key = name_key(r.rater)
        if key in seen:
            raise AnswersError(r.source, f"rater {r.rater!r} also answered in {seen[key].source} as "
                               f"{seen[key].rater!r} (names are compared case-folded, without invisible characters, "
                               "look-alike letters as Latin); one file per rater")
        seen[key] = r
    if not raters:
        raise H2RError("give at least one answers file")
    total = len(study["items"])
    for r in raters:
        if len(r.choices) < total and not allow_incomplete:
            raise AnswersError(r.source, f"rater {r.rater!r} answered {len(r.choices)} of {total} items; "
                               "finish the study or pass --allow-incomplete")
    return raters
