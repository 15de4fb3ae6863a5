"""``h2r-bench leaderboard``: validate submissions, register split manifests, build the board.

    h2r-bench leaderboard validate runs/copy-human/submission.json
    h2r-bench leaderboard add-manifest --split sim-h2r/tiny
    h2r-bench leaderboard build                # writes leaderboard/README.md and leaderboard/index.html
    h2r-bench leaderboard build --check        # exit 1 if the committed board is out of date
    h2r-bench leaderboard build --human-scores studies/scores.json   # SR / preference from expert studies

``--board DIR`` points at another leaderboard folder (schema, manifests/, submissions/); the
default is the repository's ``leaderboard/``.
"""

from __future__ import annotations

import argparse
from pathlib import Path


def register(subparsers) -> None:
    parser = subparsers.add_parser("leaderboard", help="validate submissions and build the leaderboard",
                                   description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    actions = parser.add_subparsers(dest="action", metavar="ACTION", required=True)

    def board_arg(p):
        p.add_argument("--board", type=Path, default=None, metavar="DIR",
                       help="leaderboard folder with submission.schema.json and manifests/ (default: the repository's)")

    p = actions.add_parser("validate", help="check submission files (schema, manifest, recomputed aggregates)")
    p.add_argument("files", nargs="+", type=Path, metavar="FILE")
    board_arg(p)
    p.set_defaults(func=run_validate)

    p = actions.add_parser("build", help="write README.md and index.html from the submissions")
    p.add_argument("--submissions", type=Path, default=None, metavar="DIR", help="default: <board>/submissions")
    p.add_argument("--out", type=Path, default=None, metavar="DIR", help="default: <board>")
    p.add_argument("--check", action="store_true", help="write nothing; exit 1 if the files would change")
    p.add_argument("--human-scores", type=Path, action="append", metavar="FILE",
                   help="expert-study scores file (`h2r-bench study score`) for SR, preference and embodiment's "
                   "human component; repeatable (one per split)")
    board_arg(p)
    p.set_defaults(func=run_build)

    p = actions.add_parser("add-manifest", help="register a split manifest so submissions on it are accepted")
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("file", nargs="?", type=Path, metavar="FILE",
                     help="a manifest JSON: {split, manifest_hash, clip_ids} or a dataset's h2r_bench/manifest.json")
    src.add_argument("--split", metavar="NAME_OR_ROOT", help="a split present on disk (name or dataset root)")
    board_arg(p)
    p.set_defaults(func=run_add_manifest)


def run_validate(args) -> int:
    from h2r_bench.errors import SubmissionError
    from h2r_bench.leaderboard.manifests import known_manifests
    from h2r_bench.leaderboard.validate import validate_file

    manifests = known_manifests(args.board)
    failures: list[SubmissionError] = []
    for path in args.files:
        try:
            sub = validate_file(path, board_dir=args.board, manifests=manifests)
        except SubmissionError as err:
            failures.append(err)
            continue
        m = sub["metrics"]
        print(f"{path}: ok ({sub['method']['name']} on {m['split']}, mode {m['mode']}, {m['num_clips']} clips)")
    if len(failures) == 1:
        raise failures[0]
    if failures:
        raise SubmissionError(f"{len(failures)} of {len(args.files)} files",
                              [f"{err.path}: {p}" for err in failures for p in err.problems])
    return 0


def run_build(args) -> int:
    from h2r_bench.leaderboard.board import build_board

    changed = build_board(args.submissions, args.out, board_dir=args.board, check=args.check,
                          human_scores=args.human_scores)
    for path, did_change in changed.items():
        if args.check:
            print(f"{path}: {'out of date' if did_change else 'up to date'}")
        else:
            print(f"{path}: {'written' if did_change else 'unchanged'}")
    if args.check and any(changed.values()):
        print("run `h2r-bench leaderboard build` and commit the result")
        return 1
    return 0


def run_add_manifest(args) -> int:
    from h2r_bench.errors import SubmissionError
    from h2r_bench.leaderboard import safejson
    from h2r_bench.leaderboard.manifests import manifest_record, register_manifest, register_split

    if args.split:
        path = register_split(args.split, args.board)
    else:
        try:
            record = manifest_record(safejson.load_path(args.file))
        except safejson.JSONProblems as err:
            raise SubmissionError(args.file, err.problems) from None
        except SubmissionError as err:
            raise SubmissionError(args.file, err.problems) from None
        if not isinstance(record, dict):
            raise SubmissionError(args.file, ["(top level): a manifest is a JSON object"])
        path = register_manifest(record.get("split"), record.get("manifest_hash"), record.get("clip_ids"), args.board)
    print(f"{path}: registered")
    return 0
