"""Figures in the README and docs that come from the committed board, so that they cannot drift from it.

A figure is written as ``<!-- board:ENTRY:METRIC -->VALUE<!-- /board -->``, where ``ENTRY`` is a submission's file
name under ``leaderboard/submissions/`` without ``.json`` (``masquerade-gt-pose__sim-h2r__test__h2r``) and
``METRIC`` a metric of the registry; ``VALUE`` is the entry's aggregate at the metric's precision. The comments
do not render, so the text reads as before:

    python -m h2r_bench.leaderboard.figures --write      # README.md and docs/**/*.md from the board
    python -m h2r_bench.leaderboard.figures --check      # exit 1 naming each figure that differs

``tests/test_docs_figures.py`` runs the check, so a board rebuilt with other numbers fails until the docs follow.
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

from h2r_bench.errors import H2RError

FIGURE = re.compile(r"<!-- board:(?P<entry>[A-Za-z0-9._-]+):(?P<metric>[a-z_]+) -->(?P<value>[^<]*)<!-- /board -->")
REPO = Path(__file__).resolve().parents[2]
DOCS = ("README.md", "docs")


def board_value(board: Path, entry: str, metric: str, where: str) -> str:
    """The committed entry's aggregate of ``metric``, formatted at the registry's precision."""
    from h2r_bench import safejson
    from h2r_bench.metrics.registry import METRICS

    if metric not in METRICS:
        raise H2RError(f"{where}: unknown metric {metric!r} in a board figure")
    path = board / "submissions" / f"{entry}.json"
    try:
        sub = safejson.load_path(path)
    except (OSError, safejson.JSONProblems):
        raise H2RError(f"{where}: the board has no readable entry {path.name} for a figure") from None
    agg = (sub.get("metrics", {}).get("aggregates", {}) or {}).get(metric) or {}
    return METRICS[metric].format(agg.get("value"))


def update(text: str, board: Path, where: str) -> tuple[str, list[str]]:
    """``text`` with every figure set from the board, and a line per figure that changed."""
    changed = []

    def put(match: re.Match) -> str:
        value = board_value(board, match["entry"], match["metric"], where)
        if value != match["value"]:
            changed.append(f"{where}: {match['entry']} {match['metric']}: {match['value']!r} -> {value!r}")
        return f"<!-- board:{match['entry']}:{match['metric']} -->{value}<!-- /board -->"

    return FIGURE.sub(put, text), changed


def documents(root: Path = REPO) -> list[Path]:
    out = []
    for name in DOCS:
        path = root / name
        out += sorted(path.rglob("*.md")) if path.is_dir() else [path] if path.is_file() else []
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    action = parser.add_mutually_exclusive_group(required=True)
    action.add_argument("--write", action="store_true", help="set every figure from the board")
    action.add_argument("--check", action="store_true", help="change nothing; exit 1 if a figure differs")
    parser.add_argument("--board", type=Path, default=REPO / "leaderboard")
    args = parser.parse_args(argv)
    stale = []
    for path in documents():
        text = path.read_text(encoding="utf-8")
        new, changed = update(text, args.board, str(path.relative_to(REPO)))
        stale += changed
        if changed and args.write:
            from h2r_bench.atomic import write_text_atomic

            write_text_atomic(path, new)
    for line in stale:
        print(line)
    if args.check and stale:
        print(f"{len(stale)} figure(s) differ from the board: run `python -m h2r_bench.leaderboard.figures --write`")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
