r"""``h2r-bench leaderboard``: validate submissions, register split manifests, build the board.

    h2r-bench leaderboard validate runs/copy-human/submission.json
    h2r-bench leaderboard verify --pred runs/sim-h2r_tiny/copy-human-h2r/predictions \
        runs/sim-h2r_tiny/copy-human-h2r/submission.json --out leaderboard/submissions/copy-human__sim-h2r__tiny__h2r.json
    h2r-bench leaderboard add-manifest --split sim-h2r/tiny     # with the reference videos' I3D features
    h2r-bench leaderboard build                # writes leaderboard/README.md and leaderboard/index.html
    h2r-bench leaderboard build --check        # rebuild in memory, write nothing; exit 1 naming each board file that differs
    h2r-bench leaderboard build --human-scores studies/scores.json   # SR / preference from expert studies
    h2r-bench leaderboard init my-board        # a new board: the installed schema and manifests, no entries

The board folder (schema, manifests/, submissions/, verified/) is ``--board DIR``; without it, ``./leaderboard``
when the current folder has one (it holds submission.schema.json). ``validate`` alone, which writes nothing, then
falls back to the schema and manifests installed with the package, so a submission can be checked from any folder.
``verify`` (its record), ``build`` (its files, unless --check or --out) and ``add-manifest`` write into the board and
never fall back: without --board and without ./leaderboard they stop and say what to pass.
``validate`` checks a submission against itself and the board (rows, intervals, FVD from the
features, oracles from the data): tier *self-reported*. ``verify`` recomputes every number from the
prediction videos (exec SR by executing them again) and writes the board's record of it,
``<board>/verified/<entry>.json`` with their sha256: tier *verified*. Nothing inside a submission
gives that tier.
"""

from __future__ import annotations

import argparse
from pathlib import Path


def register(subparsers) -> None:
    parser = subparsers.add_parser("leaderboard", help="validate submissions and build the leaderboard",
                                   description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    actions = parser.add_subparsers(dest="action", metavar="ACTION", required=True)

    def board_arg(p, writes: bool = True):
        fallback = ("else the schema and manifests installed with the package (read-only)" if not writes else
                    "else an error: nothing is written into the installed copy")
        p.add_argument("--board", type=Path, default=None, metavar="DIR",
                       help=f"leaderboard folder with submission.schema.json and manifests/ (default: ./leaderboard "
                       f"when the current folder has one; {fallback})")

    p = actions.add_parser("validate", help="check submission files (schema, manifest, recomputed aggregates)")
    p.add_argument("files", nargs="+", type=Path, metavar="FILE")
    board_arg(p, writes=False)
    p.set_defaults(func=run_validate)

    p = actions.add_parser("verify", help="recompute a submission from its prediction videos and record it (tier verified)")
    p.add_argument("submission", type=Path, metavar="SUBMISSION")
    p.add_argument("--pred", type=Path, required=True, metavar="DIR", help="the folder of <clip_id>.mp4 predictions")
    p.add_argument("--split", help="split name or root holding the reference videos (default: the submission's split)")
    p.add_argument("--out", type=Path, help="where the verified submission goes (default: replace SUBMISSION)")
    p.add_argument("--name", help="the method's name on the board, replacing the submission's (e.g. a second entry "
                   "of one model: mitty-20-steps)")
    p.add_argument("--rerun", action="store_true",
                   help="also run the run record's registered model again in the claimed mode (proves the mode)")
    p.add_argument("--execute", action=argparse.BooleanOptionalAction, default=None,
                   help="run the predictions again in the simulator and require the submission's exec SR (default: "
                   "when it has one); --no-execute leaves exec SR self-reported")
    p.add_argument("--device", default="cpu", help="torch device for I3D (default cpu)")
    p.add_argument("--clip-weights", metavar="ID_OR_DIR", help="CLIP hub id or local directory, as the submission's "
                   "evaluation used (default openai/clip-vit-base-patch32; `off` when it has no CLIP similarity)")
    p.add_argument("--dreamsim-weights", metavar="DIR", help="DreamSim cache directory, as for eval (`off` when the "
                   "submission has no DreamSim similarity)")
    board_arg(p)
    p.set_defaults(func=run_verify)

    p = actions.add_parser("build", help="write README.md and index.html from the submissions")
    p.add_argument("--submissions", type=Path, default=None, metavar="DIR", help="default: <board>/submissions")
    p.add_argument("--out", type=Path, default=None, metavar="DIR", help="default: <board> (--board, or ./leaderboard)")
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

    p = actions.add_parser("init", help="start a new board folder from the installed schema and split manifests")
    p.add_argument("folder", type=Path, nargs="?", default=Path("leaderboard"), metavar="DIR",
                   help="a new or empty folder (default: ./leaderboard)")
    p.set_defaults(func=run_init)


def run_validate(args) -> int:
    from h2r_bench.errors import SubmissionError
    from h2r_bench.leaderboard.manifests import known_manifests, resolve_board
    from h2r_bench.leaderboard.validate import validate_entry

    board = resolve_board(args.board, writes=False)
    manifests = known_manifests(board)
    failures: list[SubmissionError] = []
    for path in args.files:
        try:
            sub, facts = validate_entry(path, board_dir=board, manifests=manifests)
        except SubmissionError as err:
            failures.append(err)
            continue
        m = sub["metrics"]
        print(f"{path}: ok ({sub['method']['name']} on {m['split']}, mode {m['mode']}, {m['num_clips']} clips, "
              f"{facts.tier})")
    if len(failures) == 1:
        raise failures[0]
    if failures:
        raise SubmissionError(f"{len(failures)} of {len(args.files)} files",
                              [f"{err.path}: {p}" for err in failures for p in err.problems])
    return 0


def run_verify(args) -> int:
    from h2r_bench.checks import writable_folder
    from h2r_bench.leaderboard.manifests import resolve_board
    from h2r_bench.leaderboard.submission import write_submission
    from h2r_bench.leaderboard.verified import record_path, write_record
    from h2r_bench.leaderboard.verify import verify_submission
    from h2r_bench.metrics.registry import METRICS

    out = args.out or args.submission
    board = resolve_board(args.board, writes=True)  # the record goes there: never the installed copy unasked
    writable_folder(out.parent, "--out")
    writable_folder(record_path(board, out).parent, "--board")
    sub, record = verify_submission(args.submission, args.pred, split=args.split, board_dir=board,
                                    rerun=args.rerun, execute=args.execute, device=args.device,
                                    clip_weights=args.clip_weights, dreamsim_weights=args.dreamsim_weights,
                                    name=args.name)
    write_submission(sub, out)
    where = write_record(board, out, record)
    m = sub["metrics"]
    print(f"{out}: verified ({sub['method']['name']} on {m['split']}, mode {m['mode']}, {m['num_clips']} clips, "
          f"{len(record['predictions'])} prediction hashes); record {where}")
    for line in record["mode"]["evidence"]:
        print(f"  mode evidence: {line}")
    ex = record["exec_sr"]
    print(f"  exec SR: {'re-executed, ' + METRICS['exec_sr'].format(ex['value']) if ex['re_executed'] else ex['reason']}")
    return 0


def run_build(args) -> int:
    from h2r_bench.leaderboard.board import build_board
    from h2r_bench.leaderboard.manifests import resolve_board

    board = resolve_board(args.board, writes=not args.check and args.out is None)
    changed = build_board(args.submissions, args.out, board_dir=board, check=args.check,
                          human_scores=args.human_scores)
    for path, did_change in changed.items():
        if args.check:
            print(f"{path}: {'out of date' if did_change else 'up to date'}")
        else:
            print(f"{path}: {'written' if did_change else 'unchanged'}")
    stale = [str(path) for path, did_change in changed.items() if did_change]
    if args.check and stale:  # nothing was written: the board was rebuilt in memory and compared
        print(f"out of date: {', '.join(stale)}; run `h2r-bench leaderboard build` and commit the result")
        return 1
    return 0


def run_add_manifest(args) -> int:
    from h2r_bench.errors import SubmissionError
    from h2r_bench import safejson
    from h2r_bench.leaderboard.manifests import manifest_record, register_manifest, register_split, resolve_board

    args.board = resolve_board(args.board, writes=True)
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
        path = register_manifest(record.get("split"), record.get("manifest_hash"), record.get("clip_ids"), args.board,
                                 features=record.get("features"))
    print(f"{path}: registered")
    return 0


def run_init(args) -> int:
    from h2r_bench.leaderboard.manifests import MANIFESTS_DIR, init_board

    folder = init_board(args.folder)
    count = len(list((folder / MANIFESTS_DIR).glob("*.json")))
    print(f"{folder}: a new board (the installed schema and {count} split manifests, no entries); write into it "
          f"with --board {folder}")
    return 0
