"""Build the board: validate every submission, rank within (split, mode), write README.md and index.html.

The table model (columns, ranking, entries) lives in ``table``; ``markdown`` and ``page`` render it.
The output is deterministic (no timestamps), so `build --check` can tell whether the committed board
is up to date.
"""

from __future__ import annotations

from pathlib import Path

from h2r_bench.errors import H2RError, SubmissionError
from h2r_bench.leaderboard.manifests import SUBMISSIONS_DIR, known_manifests, resolve_board
from h2r_bench.leaderboard.table import (Cell, Entry, SplitBoard, entry_from_submission, generalization_gaps,
                                         rank_board)
from h2r_bench.leaderboard.verified import rows_digest


def collect(submissions_dir: str | Path, *, board_dir: str | Path | None = None,
            human_scores: list[str | Path] | None = None) -> list[SplitBoard]:
    """Validate every ``*.json`` under ``submissions_dir`` and group them by split.

    Raises ``SubmissionError`` (listing every bad file) when any submission is rejected, when two submissions claim
    the same (method, split version, mode), when a method's name is a look-alike of another entry's (one
    ``text.name_key``: case, confusable letters, dashes, spaces, invisible characters), or when two verified records
    list one set of prediction files with different numbers.
    """
    from h2r_bench.leaderboard.validate import validate_entry

    submissions_dir = Path(submissions_dir)
    manifests = known_manifests(board_dir)
    entries: list[Entry] = []
    problems: list[str] = []
    verified_rows: dict[str, tuple[str, str]] = {}  # entry source -> (its prediction hashes, its per-clip numbers)
    for path in sorted(submissions_dir.rglob("*.json")):
        try:
            sub, facts = validate_entry(path, board_dir=board_dir, manifests=manifests)
        except SubmissionError as err:
            problems += [f"{path.relative_to(submissions_dir)}: {p}" for p in err.problems]
            continue
        entry = entry_from_submission(sub, str(path.relative_to(submissions_dir)), facts)
        # SR, preference and embodiment's human component: only from the maintainer's scores files, bound to the
        # entry's verified prediction files (never the submission's own claim, never a name)
        from h2r_bench.errors import ScoreFileError
        from h2r_bench.study.scores import board_cells

        try:
            study = board_cells(human_scores or [], sub, facts.predictions)
        except ScoreFileError as err:
            raise H2RError(f"--human-scores {err}") from None
        for name, (value, ci, reason) in study.items():
            entry.cells[name] = Cell(value, ci, reason)
        if facts.tier == "verified" and entry.cells["exec_sr"].value is not None and not facts.exec_sr_verified:
            entry.self_reported = ("exec SR",)
        if facts.tier == "verified":
            verified_rows[entry.source] = (_hashes_key(facts.predictions), rows_digest(sub))
        entries.append(entry)
    problems += _name_problems(entries) + _shared_video_problems(verified_rows)
    if problems:
        raise SubmissionError(submissions_dir, problems)
    boards: dict[tuple[str, str], SplitBoard] = {}
    for e in entries:  # one table per split version: entries on different manifests are not comparable
        key = (e.split, e.manifest_hash)
        boards.setdefault(key, SplitBoard(e.split, e.manifest_hash, e.num_clips)).entries.append(e)
    versions: dict[str, int] = {}
    for split, _ in boards:
        versions[split] = versions.get(split, 0) + 1
    agreement = load_agreement(board_dir)
    shipped = {split: shipped_manifest(split) for split in versions}
    for (split, digest), b in boards.items():
        rank_board(b, agreement)
        b.label = version_label(split, digest, versions[split], shipped[split])
    out = [boards[k] for k in sorted(boards)]
    # only between one version of each split: the one that ships with h2r-bench where it has rows, else its only one
    current = {b.split: b for b in out if versions[b.split] == 1}
    current.update({b.split: b for b in out if b.manifest_hash == shipped[b.split]})
    generalization_gaps(list(current.values()))
    return out


def shipped_manifest(split: str) -> str | None:
    """The manifest hash of ``split`` as it ships with h2r-bench (``h2r_bench.splits.SHIPPED``), else None."""
    from h2r_bench.splits import SPLITS, resolve_split

    if split not in SPLITS or not SPLITS[split].shipped:
        return None
    try:
        return resolve_split(split).manifest_hash
    except H2RError:
        return None


def version_label(split: str, digest: str, versions: int, shipped: str | None) -> str:
    """A table's name: the split, and where the board holds rows on several versions of it, which one this is: the
    shipped version keeps the plain name, the others are "an earlier rendering" (a split rendered again ships new
    bytes; those rows stay under their own name until they are made again on the shipped one); versions of a split
    that does not ship are told apart by their hash."""
    if versions == 1 or digest == shipped:
        return split
    return f"{split} (earlier rendering {digest[7:19]})" if shipped is not None else f"{split} ({digest[7:19]})"


def _name_problems(entries: list[Entry]) -> list[str]:
    """One entry per (method, split version, mode); no name a look-alike of another's (``text.name_key``)."""
    from h2r_bench.text import name_key

    problems: list[str] = []
    seen: dict[tuple[str, str, str, str], str] = {}
    names: dict[str, Entry] = {}
    for e in entries:
        key = (name_key(e.method), e.split, e.manifest_hash, e.mode)
        first = names.setdefault(key[0], e)
        if first.method != e.method:
            problems.append(f"{e.source}: method.name: {e.method!r} looks like {first.method!r} of {first.source} "
                            f"(one name once case, look-alike letters, dashes, spaces and invisible characters are "
                            f"set aside); use that entry's exact name, or a name of its own")
        elif key in seen:
            problems.append(f"{e.source}: method.name: {e.method!r} on {e.split} ({e.mode}) is also in {seen[key]}")
        seen.setdefault(key, e.source)
    return problems


def _hashes_key(predictions: dict[str, str] | None) -> str:
    return "\n".join(f"{c} {h}" for c, h in sorted((predictions or {}).items()))


def _shared_video_problems(verified_rows: dict[str, tuple[str, str]]) -> list[str]:
    """Two verified records of one set of prediction files must carry the same per-clip numbers."""
    problems: list[str] = []
    first: dict[str, tuple[str, str]] = {}
    for source, (videos, numbers) in sorted(verified_rows.items()):
        other = first.setdefault(videos, (source, numbers))
        if other[1] != numbers:
            problems.append(f"{source}: its verified record lists the same prediction files as {other[0]}'s, with "
                            "different per-clip numbers; one set of videos has one set of numbers: verify both again")
    return problems


def load_agreement(board_dir: str | Path | None) -> dict | None:
    """The board's ``rule-agreement.json`` (the validity panel's measurement), or None when it has none."""
    from h2r_bench import safejson
    from h2r_bench.leaderboard.table import AGREEMENT_FILE

    path = Path(board_dir or resolve_board(None, writes=False)) / AGREEMENT_FILE
    if not path.is_file():
        return None
    try:
        record = safejson.load_path(path)
    except safejson.JSONProblems as err:
        raise SubmissionError(path, err.problems) from None
    return record if isinstance(record, dict) else None


def build_board(
    submissions_dir: str | Path | None = None,
    out_dir: str | Path | None = None,
    *,
    board_dir: str | Path | None = None,
    check: bool = False,
    human_scores: list[str | Path] | None = None,
) -> dict[Path, bool]:
    """Write ``README.md`` and ``index.html`` into ``out_dir``; return ``{path: changed}``.

    With ``check=True`` nothing is written; the result says which files would change. ``board_dir`` None: the
    board of :func:`~h2r_bench.leaderboard.manifests.resolve_board` (``./leaderboard``; the installed copy only
    when nothing is written into it: ``check``, or an ``out_dir`` of its own).
    """
    from h2r_bench.leaderboard.markdown import render_markdown
    from h2r_bench.leaderboard.page import render_html

    board_dir = Path(board_dir or resolve_board(None, writes=not check and out_dir is None))
    submissions_dir = Path(submissions_dir or board_dir / SUBMISSIONS_DIR)
    out_dir = Path(out_dir or board_dir)
    if not submissions_dir.is_dir():
        raise H2RError(f"--submissions {submissions_dir}: does not exist or is not a folder; nothing was built")
    boards = collect(submissions_dir, board_dir=board_dir, human_scores=human_scores)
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
