"""Per-clip model diagnostics (latency, cost, failure counts): kept per clip in the run folder, merged into results.

A model exposes ``VideoModel.diagnostics(clip_id) -> {key: number | str | short list}``; the runner writes each
clip's dict to ``OUT/diagnostics/<clip_id>.json`` beside its prediction (atomically, so ``--resume``
and several ranks keep them), and after evaluation puts them in the clip's ``per_clip`` row under
``"diagnostics"`` and a summary in metrics.json::

    "diagnostics": {"cost": {"sum": 0.4, "mean": 0.1, "n": 4}, "latency_s": {...}}   # numeric keys only
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from collections.abc import Callable
from typing import Any

from h2r_bench.atomic import write_json_atomic
from h2r_bench.dataset.record import check_clip_id

DIAGNOSTICS_DIR = "diagnostics"


MAX_LIST = 20  # the submission schema's bound on a list-valued diagnostic


def _check_scalar(value: Any, where: str) -> None:
    if value is not None and not isinstance(value, (bool, int, float, str)):
        raise TypeError(f"{where}: {value!r} is not a JSON scalar")
    if isinstance(value, float) and not math.isfinite(value):
        raise ValueError(f"{where}: {value} is not finite")


def write_clip_diagnostics(out: Path, clip_id: str, values: dict[str, Any]) -> None:
    if not values:
        return
    clean = {}
    for key, value in values.items():
        where = f"diagnostics[{key!r}] of clip {clip_id}"
        if isinstance(value, (list, tuple)):
            if len(value) > MAX_LIST:
                raise ValueError(f"{where}: a list of {len(value)} items, at most {MAX_LIST}")
            for item in value:
                _check_scalar(item, where)
            value = list(value)
        else:
            _check_scalar(value, where)
        clean[str(key)] = value
    write_json_atomic(Path(out) / DIAGNOSTICS_DIR / f"{check_clip_id(clip_id)}.json", clean)


def load_diagnostics(out: Path, clip_ids: list[str]) -> dict[str, dict[str, Any]]:
    folder = Path(out) / DIAGNOSTICS_DIR
    found = {}
    for clip_id in clip_ids:
        path = folder / f"{clip_id}.json"
        if path.is_file():
            found[clip_id] = json.loads(path.read_text())
    return found


def merge_diagnostics(result: dict[str, Any], out: Path, check: Callable[[str, dict], dict] | None = None) -> None:
    """Add each clip's diagnostics to its per_clip row and their sums/means to ``result["diagnostics"]``.

    ``check(clip_id, diagnostics)`` may compare them with the split's metadata (e.g. Masquerade's
    left/right swaps); it runs after every video is written, so the metadata cannot reach the output.
    """
    found = load_diagnostics(out, [row["clip_id"] for row in result["per_clip"]])
    if check is not None:
        found = {clip_id: check(clip_id, values) for clip_id, values in found.items()}
    if not found:
        return
    totals: dict[str, list[float]] = {}
    for row in result["per_clip"]:
        values = found.get(row["clip_id"])
        if values:
            row["diagnostics"] = values
            for key, value in values.items():
                if isinstance(value, (int, float)):  # booleans count the clips where true
                    totals.setdefault(key, []).append(float(value))
    result["diagnostics"] = {k: {"sum": sum(v), "mean": sum(v) / len(v), "n": len(v)}
                             for k, v in sorted(totals.items())}
