"""The metric parts of ``leaderboard/submission.schema.json``, generated from the metrics registry.

The schema file is what outside tools read, so it stays a committed JSON file; its per-metric parts
(the ``per_clip`` row fields, the ``aggregates`` properties and which of them are required, the
embodiment components) are written from :data:`h2r_bench.metrics.METRICS` by::

    python -m h2r_bench.leaderboard.schema            # rewrite leaderboard/submission.schema.json
    python -m h2r_bench.leaderboard.schema --check    # exit 1 if the committed file is stale (a test runs it)

Everything else in the file (formats, limits, the verification record) is edited by hand.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

from h2r_bench.metrics.registry import EMBODIMENT_COMPONENTS, METRICS


def _number(x: float) -> int | float:
    return int(x) if float(x).is_integer() else x


def _bounds(info) -> dict[str, float]:
    out = {"minimum": _number(info.lower)}
    if not math.isinf(info.upper):
        out["maximum"] = _number(info.upper)
    return out


def _clip_value(info) -> dict[str, Any]:
    """One clip's value: its range, and its values (exec SR 0 or 100) or whole numbers (counts) where declared."""
    if info.values:
        return {"type": "number", "enum": [_number(v) for v in info.values]}
    return {"type": "number", **_bounds(info), **({"multipleOf": 1} if info.whole else {})}


def required_aggregates() -> list[str]:
    """Aggregates every evaluation writes (a value, or null with the reason): all but exec SR, which
    `h2r-bench execute` adds, and preference, which only a preference study gives; SR is present as null."""
    return [n for n, m in METRICS.items() if m.group != "execution" and n != "preference"]


def apply_registry(schema: dict[str, Any]) -> dict[str, Any]:
    """``schema`` with its metric parts rewritten from the registry (a new dict; the input is not changed)."""
    schema = json.loads(json.dumps(schema))
    defs = schema["$defs"]
    row = defs["clip_row"]["properties"]
    kept = {k: v for k, v in row.items() if k in ("clip_id", "diagnostics")}
    defs["clip_row"]["properties"] = {"clip_id": kept["clip_id"],
                                      **{n: _clip_value(m) for n, m in METRICS.items() if m.per_clip},
                                      "diagnostics": kept["diagnostics"]}
    aggregates = defs["metrics"]["properties"]["aggregates"]
    props = {}
    for name, info in METRICS.items():
        ref = {"$ref": "#/$defs/aggregate", "properties": {"value": _bounds(info),
                                                           "floor": {"properties": {"value": _bounds(info)}}}}
        props[name] = {"anyOf": [{"type": "null"}, ref]} if info.level == "study" else ref
    aggregates["properties"] = props
    aggregates["required"] = required_aggregates()
    aggregate = defs["aggregate"]["properties"]
    aggregate["components"]["items"]["enum"] = list(EMBODIMENT_COMPONENTS)
    return schema


def schema_path() -> Path:
    from h2r_bench.leaderboard.manifests import SCHEMA_FILE, default_board_dir

    return default_board_dir() / SCHEMA_FILE


def render(schema: dict[str, Any]) -> str:
    return json.dumps(schema, indent=2, ensure_ascii=False) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--check", action="store_true", help="exit 1 if the committed schema is not up to date")
    args = parser.parse_args(argv)
    path = schema_path()
    current = path.read_text(encoding="utf-8")
    wanted = render(apply_registry(json.loads(current)))
    if args.check:
        if current != wanted:
            print(f"{path}: stale; run `python -m h2r_bench.leaderboard.schema`", file=sys.stderr)
            return 1
        return 0
    if current != wanted:
        from h2r_bench.atomic import write_text_atomic

        write_text_atomic(path, wanted)
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
