"""``study score``: raters' answers + the private key -> per-method SR / preference / human score.

Binary studies (success, embodiment): each item's label is the majority of its raters; an item the
raters disagreed on may be settled by a consensus file (``{item: choice}`` agreed after discussion),
a tie must be, and a consensus on an item without disagreement is refused; every consensus label is
recorded with the votes it settled (``study.consensus``). Items where raters disagree are listed for the consensus
round. SR = 100 x the share of a method's clips judged success, with a 95% percentile bootstrap over
clips; the embodiment study gives per clip the share of raters answering *match* (the human
component of embodiment consistency, in [0, 1]). Preference: each rater's pick on each item is one
vote; a method's share = 100 x its votes / all votes, with a bootstrap over items. Agreement:
Fleiss' and Randolph's kappa and raw agreement over items rated by every rater (categories: the
choices, or for preference the methods).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from h2r_bench.errors import H2RError
from h2r_bench.text import printable
from h2r_bench.metrics.bootstrap import bootstrap_ci, bootstrap_statistic_ci
from h2r_bench.study.agreement import agreement
from h2r_bench.study.answers import RaterAnswers, load_all
from h2r_bench.study.layout import KEY_FILE, KEY_FORMAT, KINDS, PAGE_DIR, STUDY_FILE, STUDY_FORMAT

BOOTSTRAP = {"num_samples": 1000, "seed": 0, "level": 0.95}


def _read_json(path: Path, what: str) -> Any:
    """A JSON file under the size, depth, NaN and duplicate-key limits of ``safejson``; one line on failure."""
    from h2r_bench import safejson

    try:
        return safejson.load_path(path)
    except safejson.JSONProblems as err:
        raise H2RError(f"{what} {path}: not acceptable JSON ({printable(err, 200)})") from None
    except OSError as err:
        raise H2RError(f"{what} {path}: cannot read ({err.strerror})") from None


def load_study(folder: str | Path) -> tuple[dict[str, Any], dict[str, Any]]:
    """(public study, private key) of a folder written by ``study make``."""
    folder = Path(folder)
    out = []
    for path, fmt in ((folder / PAGE_DIR / STUDY_FILE, STUDY_FORMAT), (folder / KEY_FILE, KEY_FORMAT)):
        if not path.is_file():
            raise H2RError(f"{path}: not found; give the folder `h2r-bench study make --out` wrote")
        doc = _read_json(path, "study file")
        if not isinstance(doc, dict) or doc.get("format") != fmt:
            raise H2RError(f"{path}: format {printable(repr(doc.get('format') if isinstance(doc, dict) else doc), 60)}, "
                           f"expected {fmt!r}")
        out.append(doc)
    public, key = out
    if public["study"] != key["study"]:
        raise H2RError(f"{folder}: study.json is {public['study']} but key.json is {key['study']}")
    return public, key


def _load_consensus(path: str | Path | None, public: dict[str, Any]) -> dict[str, str]:
    if path is None:
        return {}
    data = _read_json(Path(path), "--consensus")
    items = {it["item"] for it in public["items"]}
    if not isinstance(data, dict):
        raise H2RError(f"--consensus {path}: expected a JSON object {{item: choice}}")
    for item, choice in data.items():
        if item not in items or not isinstance(choice, str) or choice not in public["choices"]:
            raise H2RError(f"--consensus {path}: {printable(repr(item), 60)}: {printable(repr(choice), 60)} is not an "
                           f"item of this study with one of {', '.join(public['choices'])}")
    return data


def _interval(values: np.ndarray) -> list[float]:
    """95% percentile bootstrap over clips, widened to include the value itself (it always brackets it)."""
    lo, hi = bootstrap_ci(values, **BOOTSTRAP)
    mean = float(values.mean())
    return [min(lo, mean), max(hi, mean)]


def score_study(folder: str | Path, answer_files: list[str | Path], *, consensus: str | Path | None = None,
                allow_incomplete: bool = False) -> dict[str, Any]:
    """The scores of one study: ``{"study": {...}, "methods": {label: {...}}}`` (see scores.py for the file)."""
    public, key = load_study(folder)
    raters = load_all(answer_files, public, allow_incomplete=allow_incomplete)
    kind = KINDS[public["kind"]]
    methods = list(key["methods"])
    item_ids = [it["item"] for it in public["items"]]
    full = [i for i in item_ids if all(i in r.choices for r in raters)]
    record: dict[str, Any] = {"study": public["study"], "kind": kind.name, "raters": sorted(r.rater for r in raters),
                              "num_items": len(item_ids), "bootstrap": {**BOOTSTRAP, "method": "percentile"}}
    if kind.binary:
        categories = list(public["choices"])
    else:
        categories = methods

    def category(r: RaterAnswers, item: str) -> str:
        choice = r.choices[item]
        return choice if kind.binary else key["items"][item]["candidates"][choice]

    if len(raters) >= 2 and full:
        counts = np.array([[sum(category(r, i) == c for r in raters) for c in categories] for i in full])
        record["agreement"] = agreement(counts)
    else:
        record["agreement"] = None
        record["agreement_reason"] = "needs two or more raters who answered the same items"
    per_method: dict[str, dict[str, Any]] = {m: {"model": key["methods"][m]["model"], "mode": key["methods"][m]["mode"],
                                                 "predictions": key["methods"][m].get("predictions") or {}}
                                             for m in methods}
    if kind.binary:
        _score_binary(public, key, raters, _load_consensus(consensus, public), record, per_method)
    else:
        _score_preference(public, key, raters, record, per_method, category)
    return {"split": key["split"], "manifest_hash": key["manifest_hash"], "study": record, "methods": per_method}


def _score_binary(public, key, raters, consensus, record, per_method) -> None:
    positive = public["choices"][0]
    labels: dict[str, dict[str, Any]] = {}
    disagreements, overrides = [], []
    for item in (it["item"] for it in public["items"]):
        votes = [r.choices[item] for r in raters if item in r.choices]
        info = key["items"][item]
        if not votes:
            if item in consensus:
                raise H2RError(f"--consensus: {item} was rated by nobody; a consensus settles only items the raters "
                               "disagreed on")
            continue
        yes = sum(v == positive for v in votes)
        method = next(iter(info["candidates"].values()))
        split_votes = {c: sum(v == c for v in votes) for c in public["choices"]}
        majority = None if 2 * yes == len(votes) else (2 * yes > len(votes))
        if 0 < yes < len(votes):
            disagreements.append({"item": item, "clip_id": info["clip_id"], "method": method, "votes": split_votes,
                                  "consensus": consensus.get(item)})
        elif item in consensus:  # unanimous: there is nothing to settle, and the raters' verdict stands
            raise H2RError(f"--consensus: {item} is not a disagreement (every rater answered {votes[0]!r}); a "
                           "consensus may only settle the items `study score` listed for the consensus round")
        if item in consensus:
            label = consensus[item] == positive
            overrides.append({"item": item, "clip_id": info["clip_id"], "method": method, "votes": split_votes,
                              "majority": None if majority is None else (positive if majority else public["choices"][1]),
                              "consensus": consensus[item]})
        else:
            label = majority
        labels[item] = {"clip_id": info["clip_id"], "method": method, "label": label, "share": yes / len(votes),
                        "votes": len(votes)}
    ties = [i for i, v in labels.items() if v["label"] is None]
    if ties:
        raise H2RError(f"{len(ties)} item(s) tied ({', '.join(ties[:10])}); decide them in a consensus file "
                       "(--consensus FILE with {item: choice})")
    record["disagreements"] = disagreements
    record["consensus"] = overrides  # every label a consensus decided, beside the votes it settled
    for method, entry in per_method.items():
        rows = {v["clip_id"]: v for v in labels.values() if v["method"] == method}
        if not rows:
            continue
        clips = sorted(rows)
        if record["kind"] == "success":
            values = np.array([100.0 * rows[c]["label"] for c in clips])
            entry["sr"] = {"value": float(values.mean()), "ci95": _interval(values), "n": len(clips),
                           "study": record["study"]}
            entry["per_clip_success"] = {c: int(rows[c]["label"]) for c in clips}
        else:
            values = np.array([rows[c]["share"] for c in clips])
            entry["human_score"] = {c: rows[c]["share"] for c in clips}
            entry["human_score_mean"] = {"value": float(values.mean()), "ci95": _interval(values), "n": len(clips),
                                         "study": record["study"]}


def _score_preference(public, key, raters, record, per_method, category) -> None:
    items = [it["item"] for it in public["items"]]
    methods = list(per_method)
    votes = np.zeros((len(items), len(methods)))  # votes per item for each method
    for i, item in enumerate(items):
        for r in raters:
            if item in r.choices:
                votes[i, methods.index(category(r, item))] += 1
    answered = votes.sum(axis=1) > 0
    votes = votes[answered]
    if not len(votes):
        raise H2RError("no preference answers to score")
    total = votes.sum()
    record["disagreements"] = [
        {"item": items[i], "clip_id": key["items"][items[i]]["clip_id"],
         "votes": {m: int(votes[k, j]) for j, m in enumerate(methods) if votes[k, j]}}
        for k, i in enumerate(np.flatnonzero(answered)) if (votes[k] > 0).sum() > 1
    ]
    for j, method in enumerate(methods):
        value = 100.0 * votes[:, j].sum() / total
        lo, hi = bootstrap_statistic_ci(len(votes), lambda idx, j=j: 100.0 * votes[idx, j].sum() / votes[idx].sum(),
                                        **BOOTSTRAP)
        per_method[method]["preference"] = {"value": value, "ci95": [min(lo, value), max(hi, value)],
                                            "n": int(len(votes)), "votes": int(votes[:, j].sum()),
                                            "study": record["study"]}
