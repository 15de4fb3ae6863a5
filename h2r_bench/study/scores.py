"""The human-scores file: what expert studies measured, read by ``eval --human-scores`` and ``leaderboard build``.

Format ``h2r-bench.human-scores`` version 2 (one file per split version; ``study score --out FILE``
merges a new study into an existing file, replacing that study's kind for its methods)::

    {"format": "h2r-bench.human-scores", "format_version": 2,
     "split": "sim-h2r/test", "manifest_hash": "sha256:...",
     "studies": [{"study": "study-3f2a...", "kind": "success" | "preference" | "embodiment",
                  "raters": ["ana", "ben", "eve"], "num_items": 150,
                  "agreement": {"fleiss_kappa", "randolph_kappa", "raw_agreement", "unanimous", "items",
                                "raters_per_item", "categories"} | null,
                  "disagreements": [{"item", "clip_id", "method"?, "votes": {choice: count}, "consensus"?}],
                  "consensus": [{"item", "clip_id", "method", "votes", "majority", "consensus"}],  # every override
                  "bootstrap": {"num_samples", "seed", "level", "method"}}],
     "methods": {"<label>": {"model": "<model name as in metrics.json>", "mode": "h2r" | "hi2r",
                             "predictions": {clip_id: "sha256:..."},      # every rated prediction file
                             "sr": {"value": 0-100, "ci95": [lo, hi], "n": clips, "study": id},          # success
                             "per_clip_success": {clip_id: 0 | 1},                                          # success
                             "preference": {"value": 0-100, "ci95": [lo, hi], "n": items, "votes", "study"},# preference
                             "human_score": {clip_id: 0-1},                                                # embodiment
                             "human_score_mean": {"value": 0-1, "ci95", "n", "study"}}}}                   # embodiment

Scores bind to the rated videos: ``eval --human-scores`` attaches a method's scores only to predictions
whose files have the rated sha256 (and the method's name and mode), and ``leaderboard build`` only to
an entry whose verified prediction hashes (``leaderboard/verified/``) are the rated ones; a name alone
never carries a score. :func:`~h2r_bench.study.scores_check.check_scores` refuses, with one line naming the file and field, anything
else: a value out of range, an interval that does not bracket it, an ``n`` that is not the number of
rated clips, an SR that is not the mean of its per-clip successes, a study id the file does not hold.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from h2r_bench.atomic import write_json_atomic
from h2r_bench.errors import ScoreFileError
from h2r_bench.study.scores_check import FORMAT, FORMAT_VERSION, check_scores  # noqa: F401  (FORMAT*: this API)
from h2r_bench.text import printable

SUBMITTED_FIELDS = ("sr", "preference", "human_score")  # what a submission's attached study carries
_KIND_FIELDS = {"success": ("sr", "per_clip_success"), "preference": ("preference",),
                "embodiment": ("human_score", "human_score_mean")}


def is_scores_file(path: str | Path) -> bool:
    """True for a JSON file of this format (a CSV / ``{clip_id: score}`` file of human scores is not)."""
    from h2r_bench import safejson

    path = Path(path)
    if path.suffix.lower() != ".json" or not path.is_file():
        return False
    try:
        doc = safejson.load_path(path)
    except (safejson.JSONProblems, OSError):
        return False
    return isinstance(doc, dict) and doc.get("format") == FORMAT


def load_scores(path: str | Path) -> dict[str, Any]:
    from h2r_bench import safejson

    path = Path(path)
    try:
        doc = safejson.load_path(path)  # bounded size and depth: a hostile file is one line, not a RecursionError
    except safejson.JSONProblems as err:
        raise ScoreFileError(path, f"not acceptable JSON ({printable(err, 200)})") from None
    except OSError as err:
        raise ScoreFileError(path, f"cannot read a human-scores JSON file ({err.strerror})") from None
    return check_scores(doc, path)


def merge_scores(scored: dict[str, Any], path: str | Path) -> dict[str, Any]:
    """Fold one ``score_study`` result into the file at ``path`` (created if absent); written atomically."""
    path = Path(path)
    if path.exists():
        doc = load_scores(path)
        if doc["manifest_hash"] != scored["manifest_hash"]:
            raise ScoreFileError(path, f"holds scores for {doc['split']} {doc['manifest_hash'][:19]}..., this study "
                                 f"is on {scored['split']} {scored['manifest_hash'][:19]}...; use another --out")
    else:
        doc = {"format": FORMAT, "format_version": FORMAT_VERSION, "split": scored["split"],
               "manifest_hash": scored["manifest_hash"], "studies": [], "methods": {}}
    study = scored["study"]
    doc["studies"] = [s for s in doc["studies"] if s["study"] != study["study"]] + [study]
    for label, entry in scored["methods"].items():
        old = doc["methods"].setdefault(label, {"model": entry["model"], "mode": entry["mode"], "predictions": {}})
        if (old["model"], old["mode"]) != (entry["model"], entry["mode"]):
            raise ScoreFileError(path, f"method {label!r} is {old['model']} ({old['mode']}) there but "
                                 f"{entry['model']} ({entry['mode']}) in this study; label the run differently")
        clash = [c for c, h in entry["predictions"].items() if old["predictions"].get(c, h) != h]
        if clash:
            raise ScoreFileError(path, f"method {label!r}: clip {clash[0]} was rated as another video there; "
                                 "label the run differently")
        old["predictions"] = {**old["predictions"], **entry["predictions"]}
        for name in _KIND_FIELDS[study["kind"]]:
            old.pop(name, None)
            if name in entry:
                old[name] = entry[name]
    write_json_atomic(path, check_scores(doc, path))
    return doc


@dataclass(frozen=True)
class MethodScores:
    """What a scores file says about one run: set-level aggregates and the per-clip human score."""

    sr: dict[str, Any] | None
    preference: dict[str, Any] | None
    human_score: dict[str, float] | None
    source: dict[str, Any]  # recorded as metrics.json "human_study"


def bound_to(entry: dict[str, Any], hashes: dict[str, str]) -> str | None:
    """Why ``entry``'s scores are not about the videos of ``hashes`` (``{clip_id: sha256}``), or None when they are."""
    rated = entry["predictions"]
    for clip_id, digest in rated.items():
        if clip_id not in hashes:
            return f"the study rated clip {clip_id}, which these predictions do not hold"
        if hashes[clip_id] != digest:
            return f"clip {clip_id}: the rated video was {digest[:19]}..., this prediction file is {hashes[clip_id][:19]}..."
    return None


def method_scores(path: str | Path, model: str | None, mode: str | None, manifest_hash: str,
                  clip_ids: list[str] | None = None, pred_dir: str | Path | None = None) -> MethodScores:
    """The scores of ``(model, mode)`` on the split version ``manifest_hash``; errors say what the file holds.

    With ``pred_dir`` the scores must be about those very files (the sha256 the study recorded)."""
    doc = load_scores(path)
    if doc["manifest_hash"] != manifest_hash:
        raise ScoreFileError(path, f"scores are for {doc['split']} {doc['manifest_hash'][:19]}..., the predictions "
                             f"are evaluated on {manifest_hash[:19]}...")
    found = [(label, m) for label, m in doc["methods"].items()
             if m["model"] == model and (mode is None or m["mode"] == mode)]
    if len(found) != 1:
        known = ", ".join(f"{m['model']} ({m['mode']})" for m in doc["methods"].values()) or "none"
        what = "no" if not found else "several"
        raise ScoreFileError(path, f"{what} method {model!r} in mode {mode!r} here (it holds {known}); "
                             "pass eval --name/--mode to match one")
    label, entry = found[0]
    if pred_dir is not None:
        from h2r_bench.predictions import prediction_hashes

        present = [c for c in entry["predictions"] if clip_ids is None or c in clip_ids]
        why = bound_to(entry, prediction_hashes(Path(pred_dir), present))
        if why:
            raise ScoreFileError(path, f"{label}: the study rated other videos than {pred_dir} ({why}); scores "
                                 "follow the rated videos, not a name")
    human = entry.get("human_score")
    if human is not None and clip_ids is not None:
        missing = [c for c in clip_ids if c not in human]
        if missing:
            raise ScoreFileError(path, f"{label}: the embodiment study rated {len(human)} clips, not "
                                 f"{', '.join(missing[:5])}{' ...' if len(missing) > 5 else ''}; rate every clip")
    def agg(name):
        a = entry.get(name)
        return {"value": a["value"], "ci95": a["ci95"], "n": a["n"],
                "note": f"expert study {a['study']} (h2r-bench study score)"} if a else None

    studies = [s["study"] for s in doc["studies"] if any(
        (entry.get(f) or {}).get("study") == s["study"] for f in ("sr", "preference", "human_score_mean"))]
    source = {"file": str(path), "label": label, "studies": studies,
              "raters": {s["study"]: len(s["raters"]) for s in doc["studies"] if s["study"] in studies},
              "manifest_hash": doc["manifest_hash"], "model": entry["model"], "mode": entry["mode"],
              "scores": {k: entry[k] for k in SUBMITTED_FIELDS if k in entry}}
    return MethodScores(agg("sr"), agg("preference"), human, source)


def submission_study(metrics: dict[str, Any]) -> dict[str, Any] | None:
    """The ``study`` a submission attaches: this method's slice of the scores file that ``eval`` read."""
    source = metrics.get("human_study")
    if not source:
        return None
    keep = ("studies", "raters", "manifest_hash", "model", "mode", "scores")
    return {"format": FORMAT, "format_version": FORMAT_VERSION, **{k: source[k] for k in keep if k in source}}


def check_submission_scores(study: dict[str, Any], metrics: dict[str, Any]) -> list[str]:
    """Problems between an attached study and the numbers it must support (empty when they agree).

    SR and preference must equal the study's, and every per-clip ``human_score`` the study's rating
    of that clip. The file is not signed: this proves consistency, not that the study took place.
    """
    if study.get("format") != FORMAT or study.get("format_version") != FORMAT_VERSION:
        return [f"study: format {study.get('format')!r} v{study.get('format_version')!r}, expected {FORMAT} v{FORMAT_VERSION}"]
    problems = []
    for key, want in (("manifest_hash", metrics["manifest_hash"]), ("mode", metrics["mode"]),
                      ("model", metrics["model"]["name"])):
        if study.get(key) != want:
            problems.append(f"study.{key}: {study.get(key)!r}, but the metrics are for {want!r}")
    scores = study.get("scores") if isinstance(study.get("scores"), dict) else {}
    for name in ("sr", "preference"):
        claimed, rated = metrics["aggregates"].get(name), scores.get(name)
        if claimed is None:
            continue
        if not isinstance(rated, dict):
            problems.append(f"metrics.aggregates.{name}: claimed, but the attached study has no {name}")
        elif (claimed.get("value"), list(claimed.get("ci95") or [])) != (rated.get("value"), list(rated.get("ci95") or [])):
            problems.append(f"metrics.aggregates.{name}: {claimed.get('value')} {claimed.get('ci95')}, the study says "
                            f"{rated.get('value')} {rated.get('ci95')}")
    human = scores.get("human_score") if isinstance(scores.get("human_score"), dict) else {}
    for row in metrics["per_clip"]:
        if "human_score" in row and human.get(row["clip_id"]) != row["human_score"]:
            problems.append(f"metrics.per_clip[{row['clip_id']}].human_score: {row['human_score']}, the study says "
                            f"{human.get(row['clip_id'])}")
    return problems


def write_scores(doc: dict[str, Any], path: str | Path) -> Path:
    return write_json_atomic(path, doc)


def embodiment_cell(sub: dict[str, Any], human: dict[str, float] | None) -> tuple[float, tuple[float, float]] | None:
    """Embodiment consistency of a submission's rows recomputed with ``human`` as its human component (none:
    without one), with the submission's bootstrap settings; None when no component is left."""
    import numpy as np

    from h2r_bench.metrics.bootstrap import bootstrap_ci

    m = sub["metrics"]
    used = [c for c in (m["aggregates"].get("embodiment") or {}).get("components", []) if c != "human_score"]
    if not used and human is None:
        return None
    values = np.array([100.0 * np.mean([row[c] for c in used] + ([human[row["clip_id"]]] if human else []))
                       for row in m["per_clip"]])
    boot = m["bootstrap"]
    lo, hi = bootstrap_ci(values, num_samples=boot["num_samples"], seed=boot["seed"], level=boot["level"])
    return float(values.mean()), (lo, hi)


Cell = tuple[float | None, tuple[float, float] | None, str | None]  # (value, ci95, reason when there is none)


def board_cells(paths: list[str | Path], sub: dict[str, Any], predictions: dict[str, str] | None) -> dict[str, Cell]:
    """The study cells of a board row: ``sr``, ``preference`` (and ``embodiment`` with its human component) from
    the scores files whose rated videos are this entry's verified prediction files (``predictions``: clip id ->
    sha256, from ``leaderboard/verified/``); never from the submission's own claims, never by name."""
    m = sub["metrics"]
    unbound = ("no expert study rated these videos" if predictions is not None else
               "entry not verified: study scores attach only to verified prediction files")
    cells: dict[str, Cell] = {"sr": (None, None, unbound), "preference": (None, None, unbound)}
    if "human_score" in ((m["aggregates"].get("embodiment") or {}).get("components") or []):
        own = embodiment_cell(sub, None)  # the submitter's human component does not count
        cells["embodiment"] = (own[0], own[1], None) if own else (None, None, unbound)
    if predictions is None:
        return cells
    for path in paths:
        doc = load_scores(path)
        if doc["manifest_hash"] != m["manifest_hash"]:
            continue
        matched = [(label, e) for label, e in doc["methods"].items()
                   if e["mode"] == m["mode"] and bound_to(e, predictions) is None]
        if len(matched) > 1:
            raise ScoreFileError(path, f"methods {', '.join(label for label, _ in matched)} all rated the same videos; "
                                 "one label per run")
        for _, entry in matched:
            for name in ("sr", "preference"):
                if entry.get(name):
                    cells[name] = (float(entry[name]["value"]), tuple(entry[name]["ci95"]), None)
            human = entry.get("human_score")
            if human and all(row["clip_id"] in human for row in m["per_clip"]):
                value, ci = embodiment_cell(sub, human)
                cells["embodiment"] = (value, ci, None)
    return cells
