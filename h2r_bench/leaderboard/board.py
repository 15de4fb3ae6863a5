"""Build the board: validate every submission, rank within (split, mode), write README.md and index.html.

Ranking: FVD first, then PSNR to break ties, each in its own direction as declared by the metrics
registry (``h2r_bench.metrics.METRICS[name].higher_is_better``); a missing value ranks last. Equal
keys share a rank. The output is deterministic (no timestamps), so `build --check` can tell whether
the committed board is up to date.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from h2r_bench.errors import SubmissionError
from h2r_bench.leaderboard.manifests import SUBMISSIONS_DIR, default_board_dir, known_manifests

# Board columns: (metric name, header, decimals).
COLUMNS: tuple[tuple[str, str, int], ...] = (
    ("sr", "SR", 1),
    ("fvd", "FVD", 1),
    ("psnr", "PSNR", 2),
    ("ssim", "SSIM", 3),
    ("mse", "MSE", 4),
    ("embodiment", "Embodiment", 1),
)
RANK_BY: tuple[str, ...] = ("fvd", "psnr")
MODES: tuple[str, ...] = ("h2r", "hi2r")

# SR is judged by raters, not computed by the evaluator, so the metrics registry does not list it.
_NOT_IN_REGISTRY_HIGHER_IS_BETTER = {"sr": True}


def higher_is_better(name: str) -> bool:
    """Direction of metric ``name``, read from the metrics registry (``h2r_bench.metrics.METRICS``)."""
    from h2r_bench.metrics import METRICS

    if name in METRICS:
        return bool(METRICS[name].higher_is_better)
    return _NOT_IN_REGISTRY_HIGHER_IS_BETTER[name]


@dataclass(frozen=True)
class Cell:
    value: float | None
    ci95: tuple[float, float] | None = None
    reason: str | None = None


@dataclass
class Entry:
    """One submission as the board shows it."""

    method: str
    url: str | None
    baseline: bool
    mode: str
    split: str
    manifest_hash: str
    num_clips: int
    cells: dict[str, Cell]
    source: str
    oracle: bool = False  # the model read the reference robot video (ground-truth): a ceiling, not a method
    privileged: bool = False  # the model read the split's labels (keypoints, masks): a ceiling of its method
    rank: int = 0


@dataclass
class SplitBoard:
    split: str
    manifest_hash: str
    num_clips: int
    entries: list[Entry] = field(default_factory=list)
    label: str = ""  # the split name, plus the manifest hash when several versions have entries


def entry_from_submission(sub: dict[str, Any], source: str = "") -> Entry:
    m = sub["metrics"]
    cells = {}
    for name, _, _ in COLUMNS:
        agg = m["aggregates"].get(name)
        if not agg or agg.get("value") is None:
            cells[name] = Cell(None, None, (agg or {}).get("reason") or "not reported")
        else:
            ci = agg.get("ci95")
            cells[name] = Cell(float(agg["value"]), (float(ci[0]), float(ci[1])) if ci else None)
    meth = sub["method"]
    return Entry(meth["name"], meth["url"], meth["baseline"], m["mode"], m["split"], m["manifest_hash"],
                 m["num_clips"], cells, source, oracle=m["model"].get("oracle") is True,
                 privileged=m["model"].get("privileged") is True)


def sort_key(entry: Entry) -> tuple:
    """Ascending key: better first, missing values last."""
    key: list[Any] = []
    for name in RANK_BY:
        v = entry.cells[name].value
        missing = v is None
        key += [missing, 0.0 if missing else (-v if higher_is_better(name) else v)]
    return tuple(key)


def rank_entries(entries: list[Entry]) -> list[Entry]:
    """Sort by (mode, rank key, method name) and set ``rank`` within each mode (ties share a rank)."""
    order = {m: i for i, m in enumerate(MODES)}
    entries = sorted(entries, key=lambda e: (order.get(e.mode, len(order)), e.mode, sort_key(e), e.method.lower()))
    pos = 0
    for i, e in enumerate(entries):
        prev = entries[i - 1] if i else None
        pos = 1 if prev is None or prev.mode != e.mode else pos + 1
        tied = prev is not None and prev.mode == e.mode and sort_key(prev) == sort_key(e)
        e.rank = prev.rank if tied else pos
    return entries


def collect(submissions_dir: str | Path, *, board_dir: str | Path | None = None) -> list[SplitBoard]:
    """Validate every ``*.json`` under ``submissions_dir`` and group them by split.

    Raises ``SubmissionError`` (listing every bad file) when any submission is rejected, or when two
    submissions claim the same (method, split version, mode).
    """
    from h2r_bench.leaderboard.validate import validate_file

    submissions_dir = Path(submissions_dir)
    manifests = known_manifests(board_dir)
    entries: list[Entry] = []
    problems: list[str] = []
    for path in sorted(submissions_dir.rglob("*.json")):
        try:
            sub = validate_file(path, board_dir=board_dir, manifests=manifests)
        except SubmissionError as err:
            problems += [f"{path.relative_to(submissions_dir)}: {p}" for p in err.problems]
            continue
        entries.append(entry_from_submission(sub, str(path.relative_to(submissions_dir))))
    seen: dict[tuple[str, str, str, str], str] = {}
    for e in entries:
        key = (e.method, e.split, e.manifest_hash, e.mode)
        if key in seen:
            problems.append(f"{e.source}: method.name: {e.method!r} on {e.split} ({e.mode}) is also in {seen[key]}")
        seen.setdefault(key, e.source)
    if problems:
        raise SubmissionError(submissions_dir, problems)
    boards: dict[tuple[str, str], SplitBoard] = {}
    for e in entries:  # one table per split version: entries on different manifests are not comparable
        key = (e.split, e.manifest_hash)
        boards.setdefault(key, SplitBoard(e.split, e.manifest_hash, e.num_clips)).entries.append(e)
    versions: dict[str, int] = {}
    for split, _ in boards:
        versions[split] = versions.get(split, 0) + 1
    for (split, digest), b in boards.items():
        b.entries = rank_entries(b.entries)
        b.label = split if versions[split] == 1 else f"{split} ({digest[7:19]})"
    return [boards[k] for k in sorted(boards)]


def fmt_value(cell: Cell, decimals: int) -> str:
    if cell.value is None or not math.isfinite(cell.value):
        return "n/a"
    return f"{cell.value:.{decimals}f}"


def fmt_cell(cell: Cell, decimals: int) -> str:
    """``21.70 [20.90, 22.50]``, ``n/a``, or the bare value when there is no interval."""
    text = fmt_value(cell, decimals)
    if cell.value is not None and cell.ci95 is not None:
        text += f" [{cell.ci95[0]:.{decimals}f}, {cell.ci95[1]:.{decimals}f}]"
    return text


def arrow(name: str) -> str:
    return "↑" if higher_is_better(name) else "↓"


def ranking_rule() -> str:
    parts = [f"{name.upper()} ({'higher' if higher_is_better(name) else 'lower'} is better)" for name in RANK_BY]
    return (f"Ranked within each split and mode by {parts[0]}, ties broken by {', then '.join(parts[1:])}; "
            "a missing value ranks last and equal values share a rank.")


NOTES = (
    "FVD is the standard recipe (Kinetics-400 I3D logits averaged over time, Fréchet distance over the "
    "split's clips); it is **not comparable** to the single-digit FVDs published in the Mitty paper.",
    "`value [low, high]`: the 95% bootstrap interval over clips (percentile method, settings recorded in "
    "each submission) for PSNR, SSIM, MSE and embodiment; FVD: a paired bootstrap over clips shifted by its bias "
    "estimate (resampled sets hold duplicate clips, which inflates FVD); SR as reported.",
    "n/a: the metric was not computed; the submission records why. *oracle*: the model read the reference "
    "robot video (a ceiling, not a method).",
)


def build_board(
    submissions_dir: str | Path | None = None,
    out_dir: str | Path | None = None,
    *,
    board_dir: str | Path | None = None,
    check: bool = False,
) -> dict[Path, bool]:
    """Write ``README.md`` and ``index.html`` into ``out_dir``; return ``{path: changed}``.

    With ``check=True`` nothing is written; the result says which files would change.
    """
    from h2r_bench.leaderboard.markdown import render_markdown
    from h2r_bench.leaderboard.page import render_html

    board_dir = Path(board_dir or default_board_dir())
    submissions_dir = Path(submissions_dir or board_dir / SUBMISSIONS_DIR)
    out_dir = Path(out_dir or board_dir)
    boards = collect(submissions_dir, board_dir=board_dir)
    outputs = {out_dir / "README.md": render_markdown(boards), out_dir / "index.html": render_html(boards)}
    changed = {}
    for path, text in outputs.items():
        changed[path] = not path.is_file() or path.read_text(encoding="utf-8") != text
        if changed[path] and not check:
            out_dir.mkdir(parents=True, exist_ok=True)
            tmp = path.with_name(f".{path.name}.tmp")
            tmp.write_text(text, encoding="utf-8")
            tmp.replace(path)
    return changed
