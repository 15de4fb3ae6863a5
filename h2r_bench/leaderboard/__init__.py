"""The leaderboard: submission files, their validation, and the built board (Markdown + static HTML).

    metrics.json --make_submission--> submission.json --validate_file--> build_board --> README.md, index.html

Modules (untrusted files are parsed by ``h2r_bench.safejson``, a layer below): ``manifests`` (the splits the board knows),
``submission`` (the file format and its schema), ``validate`` (recomputing the numbers),
``table`` (columns, entries, ranking), ``board`` (collecting and building), ``present`` (what both renderers show
alike: split order, one table per mode, folded columns, labels), ``markdown`` and ``page`` (rendering the table);
``verify`` (recomputing a submission from its videos) with ``mode_check`` (what the data shows about the mode) and
``rerun`` (regenerating with an allow-listed built-in model), ``verified`` (the board's record of it) and
``signing`` (the maintainers' Ed25519 signature that makes a record the board's); ``regenerate`` (``make board``)
and ``figures`` (the docs' numbers from the board).
"""

from h2r_bench.leaderboard.board import build_board
from h2r_bench.leaderboard.table import higher_is_better
from h2r_bench.leaderboard.manifests import default_board_dir, known_manifests, register_manifest
from h2r_bench.leaderboard.submission import load_submission, make_submission, write_submission
from h2r_bench.leaderboard.validate import check_submission, validate_file

__all__ = [
    "build_board",
    "check_submission",
    "default_board_dir",
    "higher_is_better",
    "known_manifests",
    "load_submission",
    "make_submission",
    "register_manifest",
    "validate_file",
    "write_submission",
]
