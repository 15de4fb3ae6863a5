r"""``h2r-bench leaderboard``: validate submissions, register split manifests, build the board.

    h2r-bench leaderboard validate runs/copy-human/submission.json
    export H2R_BOARD_SIGNING_KEY=PATH          # the maintainers' private key (PEM), outside the repository
    h2r-bench leaderboard verify --pred runs/sim-h2r_tiny/copy-human-h2r/predictions \
        runs/sim-h2r_tiny/copy-human-h2r/submission.json --out leaderboard/submissions/copy-human__sim-h2r__tiny__h2r.json \
        --rerun                                # also regenerate with the built-in model (proves the mode)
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
prediction videos (exec SR by executing them on sim splits) and writes the board's record of it,
``<board>/verified/<entry>.json`` with their sha256, signed with the maintainers' Ed25519 key
(``--signing-key PATH`` or ``$H2R_BOARD_SIGNING_KEY``; the public key is ``<board>/signing-key.pub``): tier
*verified*. Without the key the record is an unsigned report: everything is checked, no tier is given.
Nothing inside a submission gives that tier.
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
                   help="also run the run record's model again in the claimed mode (proves the mode); only built-in "
                   "deterministic models, with the options a run record may set (`h2r-bench models`)")
    p.add_argument("--model-arg", action="append", default=[], metavar="KEY=VALUE", dest="model_args",
                   help="an option of the rerun given by you (never taken from run.json: paths, module:Class stages)")
    p.add_argument("--execute", action=argparse.BooleanOptionalAction, default=None,
                   help="execute the predictions in the simulator and require any submitted exec SR (default: on sim "
                   "splits); --no-execute: the entry shows exec SR as not executed by verify")
    p.add_argument("--signing-key", type=Path, metavar="PATH",
                   help="the maintainers' Ed25519 private key (PEM) that signs the record (default: "
                   "$H2R_BOARD_SIGNING_KEY); without one the record is an unsigned report that gives no tier")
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
        if facts.unverified_because:
            print(f"  not verified: {facts.unverified_because}")
    if len(failures) == 1:
        raise failures[0]
    if failures:
        raise SubmissionError(f"{len(failures)} of {len(args.files)} files",
                              [f"{err.path}: {p}" for err in failures for p in err.problems])
    return 0


def signing_key(flag: Path | None, board: Path):
    """The private key that signs verify's records (``--signing-key``, else ``$H2R_BOARD_SIGNING_KEY``), checked
    against the board's public key before any work; None without one."""
    from h2r_bench.errors import SigningKeyError
    from h2r_bench.leaderboard.signing import PUBLIC_KEY_FILE, fingerprint, load_private_key, load_public_key
    from h2r_bench.leaderboard.signing import private_key_source

    source = private_key_source(flag)
    if source is None:
        return None
    key = load_private_key(*source)
    public = load_public_key(board)
    if fingerprint(key.public_key()) != fingerprint(public):
        raise SigningKeyError(f"{source[1]} {source[0]}: not the private half of {board / PUBLIC_KEY_FILE} (its key is "
                              f"{fingerprint(key.public_key())}, the board's {fingerprint(public)}); give the board's "
                              f"key, or rotate: commit the new public key as {PUBLIC_KEY_FILE} and verify every entry "
                              "again")
    return key


def run_verify(args) -> int:
    from h2r_bench.checks import writable_folder
    from h2r_bench.leaderboard.manifests import resolve_board
    from h2r_bench.leaderboard.signing import KEY_ENV, KEY_FLAG
    from h2r_bench.leaderboard.submission import write_submission
    from h2r_bench.leaderboard.verified import make_record, record_path, write_record
    from h2r_bench.leaderboard.verify import verify_submission
    from h2r_bench.metrics.registry import METRICS
    from h2r_bench.models.options import parse_model_args

    out = args.out or args.submission
    board = resolve_board(args.board, writes=True)  # the record goes there: never the installed copy unasked
    writable_folder(out.parent, "--out")
    writable_folder(record_path(board, out).parent, "--board")
    key = signing_key(args.signing_key, board)  # a wrong key is refused before hours of work
    model_args = parse_model_args(args.model_args)
    if model_args and not args.rerun:
        from h2r_bench.errors import ArgumentError

        raise ArgumentError("--model-arg: options of a rerun; give --rerun too")
    sub, fields = verify_submission(args.submission, args.pred, split=args.split, board_dir=board,
                                    rerun=args.rerun, execute=args.execute, device=args.device,
                                    clip_weights=args.clip_weights, dreamsim_weights=args.dreamsim_weights,
                                    name=args.name, model_args=model_args)
    write_submission(sub, out)
    record = make_record(out, fields, key)
    where = write_record(board, out, record)
    m = sub["metrics"]
    state = "verified and signed" if key else "checked (unsigned report)"
    print(f"{out}: {state} ({sub['method']['name']} on {m['split']}, mode {m['mode']}, {m['num_clips']} clips, "
          f"{len(record['predictions'])} prediction hashes); record {where}")
    for line in record["mode"]["evidence"]:
        print(f"  mode evidence: {line}")
    ex = record["exec_sr"]
    shown = ", ".join(f"{METRICS[n].label} {METRICS[n].format(ex[n])}" for n in METRICS if n in ex)
    print(f"  exec SR: {'executed by verify, ' + shown if ex['executed'] else ex['reason']}")
    for name, d in (ex.get("submitted_differed") or {}).items():
        print(f"  exec SR: the submitted {METRICS[name].label} differed on {d['clips']} clips (largest "
              f"{d['largest']:.3g}); the entry carries the board's execution")
    tags = [t for t in ("baseline", "privileged") if record["model"][t]]
    print(f"  board tags from the run record's model ({record['model']['name'] or 'none'}): {', '.join(tags) or 'none'}")
    if key is None:
        print(f"  unsigned: no signing key ({KEY_FLAG} PATH or ${KEY_ENV}); this report gives no tier: the entry "
              "shows as self-reported until a maintainer verifies it with the board's key")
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
