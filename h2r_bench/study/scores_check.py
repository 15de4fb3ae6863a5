"""The checks of a human-scores file (format in ``h2r_bench.study.scores``): one line naming the field at fault.

Refused: another format or version (v1 files record no rated videos), a missing or malformed
``split`` / ``manifest_hash`` / ``studies`` / ``methods``, a rater or label that ``text.check_name``
refuses, a method without the sha256 of its rated videos, a value outside [0, 100] (human scores:
[0, 1]), an interval that is not two numbers bracketing the value, an ``n`` that is not the number of
rated clips, an SR that is not 100 x the mean of ``per_clip_success``, a preference ``n`` above the
study's items, and a study id the file does not hold (or of another kind).
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any

from h2r_bench.errors import ArgumentError, ScoreFileError
from h2r_bench.text import check_name, printable

FORMAT = "h2r-bench.human-scores"
FORMAT_VERSION = 2  # 2: the rated videos' sha256, consensus overrides, checked ranges
_HASH = re.compile(r"^sha256:[0-9a-f]{64}$")


def _number(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def _check_aggregate(agg: Any, where: str, top: float, studies: dict[str, str], kind: str, n: int | None) -> str | None:
    if not isinstance(agg, dict):
        return f"{where}: expected an object {{value, ci95, n, study}}"
    value, ci = agg.get("value"), agg.get("ci95")
    if not _number(value) or not 0 <= value <= top:
        return f"{where}.value: {printable(repr(value), 40)} is not a number in [0, {top:g}]"
    if not (isinstance(ci, list) and len(ci) == 2 and all(_number(c) for c in ci)):
        return f"{where}.ci95: {printable(repr(ci), 60)} is not two numbers [low, high]"
    if not 0 <= ci[0] <= value <= ci[1] <= top:
        return f"{where}.ci95: {ci} does not bracket the value {value} inside [0, {top:g}]"
    if type(agg.get("n")) is not int or agg["n"] < 1 or (n is not None and agg["n"] != n):
        return f"{where}.n: {printable(repr(agg.get('n')), 40)}" + (f", but {n} clips were rated" if n else
                                                                    " is not a positive integer")
    if studies.get(agg.get("study")) != kind:
        return f"{where}.study: {printable(repr(agg.get('study')), 60)} is no {kind} study of this file"
    return None


def _check_method(label: str, m: Any, studies: dict[str, str], num_items: dict[str, int]) -> str | None:
    where = f"methods.{printable(label, 60)}"
    if not isinstance(m, dict) or not isinstance(m.get("model"), str) or m.get("mode") not in ("h2r", "hi2r"):
        return f"{where}: expected {{model, mode (h2r or hi2r), ...}}"
    rated = m.get("predictions")
    if not isinstance(rated, dict) or not rated or not all(isinstance(h, str) and _HASH.match(h) for h in rated.values()):
        return (f"{where}.predictions: missing or not {{clip_id: sha256}}; a scores file records the rated videos "
                "(score the study again with `h2r-bench study score`)")
    if "sr" in m or "per_clip_success" in m:
        clips = m.get("per_clip_success")
        if not isinstance(clips, dict) or not clips or not all(v in (0, 1) and type(v) is int for v in clips.values()):
            return f"{where}.per_clip_success: expected {{clip_id: 0 | 1}} beside sr"
        if not set(clips) <= set(rated):
            return f"{where}.per_clip_success: rates clips whose videos the file does not record"
        why = _check_aggregate(m.get("sr"), f"{where}.sr", 100.0, studies, "success", len(clips))
        if why:
            return why
        mean = 100.0 * sum(clips.values()) / len(clips)
        if not math.isclose(m["sr"]["value"], mean, rel_tol=1e-9, abs_tol=1e-9):
            return f"{where}.sr.value: {m['sr']['value']}, but the mean of per_clip_success is {mean:g}"
    if "preference" in m:
        pref = m["preference"]
        why = _check_aggregate(pref, f"{where}.preference", 100.0, studies, "preference", None)
        if why:
            return why
        if pref["n"] > num_items.get(pref["study"], 0):
            return f"{where}.preference.n: {pref['n']} is more than the study's {num_items.get(pref['study'], 0)} items"
    if "human_score" in m or "human_score_mean" in m:
        human = m.get("human_score")
        if not isinstance(human, dict) or not human or not all(_number(v) and 0 <= v <= 1 for v in human.values()):
            return f"{where}.human_score: expected {{clip_id: a number in [0, 1]}}"
        if not set(human) <= set(rated):
            return f"{where}.human_score: rates clips whose videos the file does not record"
        why = _check_aggregate(m.get("human_score_mean"), f"{where}.human_score_mean", 1.0, studies, "embodiment",
                               len(human))
        if why:
            return why
    return None


def check_scores(doc: Any, path: str | Path) -> dict[str, Any]:
    """``doc`` if it is a well-formed v2 scores file, else ``ScoreFileError`` naming the first problem."""
    from h2r_bench.study.layout import KINDS

    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise ScoreFileError(path, f"not a {FORMAT} file (write one with `h2r-bench study score`)")
    if doc.get("format_version") != FORMAT_VERSION:
        raise ScoreFileError(path, f"format_version {printable(repr(doc.get('format_version')), 20)}, expected "
                             f"{FORMAT_VERSION} (v1 files record no rated videos: score the study again)")
    for key, kind in (("split", str), ("manifest_hash", str), ("studies", list), ("methods", dict)):
        if not isinstance(doc.get(key), kind):
            raise ScoreFileError(path, f"{key}: missing or not a JSON {'string' if kind is str else kind.__name__}")
    if not _HASH.match(doc["manifest_hash"]):
        raise ScoreFileError(path, f"manifest_hash: {printable(repr(doc['manifest_hash']), 80)} is not sha256:<hex>")
    studies, num_items = {}, {}
    for i, st in enumerate(doc["studies"]):
        if not (isinstance(st, dict) and isinstance(st.get("study"), str) and st.get("kind") in KINDS
                and isinstance(st.get("raters"), list) and type(st.get("num_items")) is int):
            raise ScoreFileError(path, f"studies[{i}]: expected {{study, kind, raters, num_items, ...}}")
        for rater in st["raters"]:
            try:
                check_name(rater, f"studies[{i}].raters")
            except ArgumentError as err:
                raise ScoreFileError(path, str(err)) from None
        studies[st["study"]], num_items[st["study"]] = st["kind"], st["num_items"]
    for label, m in doc["methods"].items():
        try:
            check_name(label, "methods: the label")
        except ArgumentError as err:
            raise ScoreFileError(path, str(err)) from None
        why = _check_method(label, m, studies, num_items)
        if why:
            raise ScoreFileError(path, why)
    return doc
