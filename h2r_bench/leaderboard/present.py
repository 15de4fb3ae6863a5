"""What both renderers (``markdown``, ``page``) show the same way: the order of the splits, one table per mode, the
columns that are n/a on every row of a table, a method's label and its tags.

* :func:`board_order`: the main split (``sim-h2r/test``) first, so it is the page's default tab and the README's
  first section; then the other splits of its task, then the rest, each alphabetically.
* :func:`mode_tables`: a split's entries as one table per mode (``h2r``, then ``hi2r``), so that the rank column,
  which restarts in each mode, is a rank in every table.
* :func:`empty_columns`: the columns no entry of a table has a value in (SR and preference until a study exists);
  the page folds them behind a toggle, the README names them under the table.
* :func:`method_label` / :func:`shown_tags`: ``mitty (4.04M, tiny, sim-trained)``, and the entry's tags (an entry
  the rule leaves out, such as one *not executed* on a sim split, tagged with why) plus ``unranked`` for any other
  entry without a rank that is not an oracle (the table shows its rank as ``–``).
"""

from __future__ import annotations

import re

from h2r_bench.leaderboard.table import COLUMNS, MODES, Entry, SplitBoard

MAIN_SPLIT = "sim-h2r/test"  # the board's main table: the default tab, the first section
MODE_TITLES = {"h2r": "h2r: human video + task text", "hi2r": "hi2r: also the first robot frame"}
_TRAILING = re.compile(r"^(?P<head>.*?)\s*\((?P<inner>[^()]*)\)$")


def board_order(boards: list[SplitBoard]) -> list[SplitBoard]:
    """The main split first, then the other splits of its task, then the rest (each group by label)."""
    task = MAIN_SPLIT.split("/")[0]
    return sorted(boards, key=lambda b: (b.split != MAIN_SPLIT, b.split.split("/")[0] != task, b.label or b.split))


def mode_tables(board: SplitBoard) -> list[tuple[str, list[Entry]]]:
    """``[(mode, entries)]`` in the board's ranked order, ``h2r`` before ``hi2r``."""
    modes = sorted({e.mode for e in board.entries}, key=lambda m: (MODES.index(m) if m in MODES else len(MODES), m))
    return [(mode, [e for e in board.entries if e.mode == mode]) for mode in modes]


def empty_columns(entries: list[Entry]) -> list[str]:
    """The column names (registry order) that no entry of ``entries`` has a value in."""
    return [name for name, _, _ in COLUMNS if entries and all(e.cells[name].value is None for e in entries)]


def params_text(params: str | None) -> str | None:
    """A method's stated size for a label: ``4.04M (tiny, sim-trained)`` -> ``4.04M, tiny, sim-trained``."""
    if not params or not params.strip():
        return None
    text = " ".join(params.split())
    match = _TRAILING.match(text)
    if match and match["inner"].strip():
        return f"{match['head']}, {match['inner'].strip()}" if match["head"] else match["inner"].strip()
    return text


def method_label(entry: Entry) -> str:
    """``name (params)``, or the bare name when no size is stated (plain text; each renderer escapes it)."""
    params = params_text(entry.params)
    return f"{entry.method} ({params})" if params else entry.method


def shown_tags(entry: Entry) -> list[str]:
    """The entry's tags; ``unranked`` added for an entry without a rank that is not an oracle."""
    tags = list(entry.tags)  # an entry the rule leaves out says why (e.g. *not executed*)
    if entry.rank is None and not entry.oracle and not entry.unranked and "unranked" not in tags:
        tags.append("unranked")
    return tags
