r"""`h2r-bench submit`: a folder of your robot videos -> an evaluated, executed, verified row of a board.

    $ h2r-bench submit --pred mine/ --split sim-h2r/test --mode h2r --name my-model --url https://my.page \
        --params 5B --notes "1 x A100, 20 steps"
    $ h2r-bench submit --pred mine_640x360/ --split sim-h2r/tiny --name my-model --resample   # conformed once
    $ h2r-bench submit --pred mine/ --split sim-epic/seen --name my-model --board ~/h2r-bench/leaderboard

In order, from any folder: (1) with ``--resample``, the videos are conformed to the protocol (41 frames at 8 FPS,
416 x 224) once and written to ``OUT/predictions/``, which every later step reads; (2) evaluation: ``OUT/metrics.json``,
``per_clip.jsonl``, ``submission.json``; (3) on a sim split, execution in H2R-Kitchen-v0: exec SR and exec progress;
(4) verification, as the maintainers run it: every number recomputed from the videos, exec SR executed again, the
entry written to ``BOARD/submissions/<name>__<task>__<split>__<mode>.json`` and the board's record of it to
``BOARD/verified/``: signed with the maintainers' key where you hold it (``--signing-key`` or
``$H2R_BOARD_SIGNING_KEY``), else an unsigned report that gives no tier; (5) the board is rebuilt. ``OUT`` defaults
to ``./h2r-submit/<entry>/``; BOARD to ``./leaderboard`` (``--board DIR`` names another; `h2r-bench leaderboard init`
makes one). Every file written is printed.
"""

from __future__ import annotations

import argparse
from pathlib import Path


def register(subparsers: argparse._SubParsersAction) -> None:
    from h2r_bench.cli.eval import add_method_options

    parser = subparsers.add_parser("submit", help="evaluate, execute and verify a folder of predictions into a board",
                                   description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--pred", type=Path, required=True, help="folder of <clip_id>.mp4 robot videos, one per clip")
    parser.add_argument("--split", required=True, help="a registered split (e.g. sim-h2r/test); every clip of it")
    parser.add_argument("--mode", choices=("h2r", "hi2r"), default="h2r", help="the inputs your model used (default h2r)")
    add_method_options(parser)
    parser.add_argument("--resample", action="store_true",
                        help="conform other frame rates, lengths and sizes once (by timestamps: a video's frames must "
                        "span the clip's 5 s, e.g. 41 frames at 8 fps or 151 at 30 fps); the conformed videos are "
                        "written to OUT/predictions and used by every later step")
    parser.add_argument("--out", type=Path, help="the work folder (default ./h2r-submit/<entry>)")
    parser.add_argument("--board", type=Path, metavar="DIR", help="the board folder (default ./leaderboard)")
    parser.add_argument("--signing-key", type=Path, metavar="PATH",
                        help="the maintainers' private key (default $H2R_BOARD_SIGNING_KEY); without it the board's "
                        "record is an unsigned report: everything checked, tier self-reported until they verify it")
    parser.add_argument("--device", default="cpu", help="torch device for the evaluation (default cpu)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bars")
    parser.set_defaults(func=run)


def entry_name(name: str, split: str, mode: str) -> str:
    """``my-model__sim-h2r__test__h2r``: the entry's file name on the board (letters, digits, ``.``, ``-``, ``_``)."""
    import re

    from h2r_bench.errors import ArgumentError

    stem = re.sub(r"[^A-Za-z0-9._-]+", "-", name).strip(".-_")
    if not stem:
        raise ArgumentError(f"--name {name!r}: gives no file name; use letters, digits, '-' or '.'")
    return f"{stem}__{split.replace('/', '__')}__{mode}"


def conform(pred: Path, out: Path, clip_ids: list[str], progress: bool) -> Path:
    """Every prediction brought to the protocol once, losslessly, into ``out`` (an existing folder is refused)."""
    from tqdm import tqdm

    from h2r_bench.errors import ArgumentError
    from h2r_bench.predictions import check_predictions, load_prediction, write_prediction

    check_predictions(pred, clip_ids, resample=True)
    if out.exists():
        raise ArgumentError(f"--out: {out} already exists; give a new --out (conformed videos are never overwritten)")
    for cid in tqdm(clip_ids, desc="conforming", unit="clip", disable=not progress):
        write_prediction(out, cid, load_prediction(pred, cid, resample=True))
    return out


def run(args: argparse.Namespace) -> int:
    from h2r_bench.checks import writable_folder
    from h2r_bench.cli.eval import method_from
    from h2r_bench.cli.leaderboard import signing_key
    from h2r_bench.cli.run import summary
    from h2r_bench.errors import ArgumentError
    from h2r_bench.evaluate import EvalConfig, evaluate
    from h2r_bench.leaderboard.board import build_board
    from h2r_bench.leaderboard.manifests import resolve_board
    from h2r_bench.leaderboard.submission import make_submission, write_submission
    from h2r_bench.leaderboard.verified import make_record, write_record
    from h2r_bench.leaderboard.verify import sim_split, verify_submission
    from h2r_bench.predictions import check_predictions
    from h2r_bench.results import write_metrics
    from h2r_bench.splits import resolve_split

    board = resolve_board(args.board, writes=True).resolve()  # printed paths name the folder, wherever it is
    key = signing_key(args.signing_key, board)  # a wrong key is refused before any work
    split = resolve_split(args.split)
    split.require_robot("evaluate against")
    method = method_from(args, args.name or args.pred.resolve().name)
    entry = entry_name(method["name"], split.name, args.mode)
    out = (args.out or Path("h2r-submit") / entry).resolve()
    if (out / "submission.json").exists():
        raise ArgumentError(f"--out: {out} already holds a submission; give a new --out or remove it")
    writable_folder(out)
    writable_folder(board / "submissions", "--board")
    written: list[tuple[str, Path]] = []
    pred = args.pred
    if args.resample:
        pred = conform(args.pred, out / "predictions", split.clip_ids, not args.no_progress)
        written.append(("conformed videos (used by every step below)", pred))
    else:
        check_predictions(pred, split.clip_ids)
    config = EvalConfig(device=args.device, progress=not args.no_progress)
    result = evaluate(pred, split, config=config, mode=args.mode,
                      model_info={"name": method["name"], "description": method["description"], "weights": None})
    result["run"] = {"tool": "h2r-bench submit", "model": method["name"], "split": split.name,
                     "manifest_hash": split.manifest_hash, "mode": args.mode, "seed": 0, "limit": None}
    written.append(("metrics", write_metrics(result, out)))
    print(summary(result))
    if sim_split(split):
        from h2r_bench.cli.execute import summary_line
        from h2r_bench.policy.execute import execute

        done = execute(pred, str(split.root), out, progress=not args.no_progress)
        print(summary_line(done))
        written.append(("execution", out / "execute.json"))
        from h2r_bench.results import load_metrics

        result = {**load_metrics(out), "_features": result["_features"]}
    submission = write_submission(make_submission(result, method), out / "submission.json")
    written.append(("your submission", submission))
    target = board / "submissions" / f"{entry}.json"
    sub, fields = verify_submission(submission, pred, board_dir=board, device=args.device)
    written.append(("the board's entry", write_submission(sub, target)))
    record = make_record(target, fields, key)
    written.append(("the board's record" + (" (signed)" if key else " (unsigned report: no tier)"),
                    write_record(board, target, record)))
    for path in build_board(board_dir=board):
        written.append(("the board", path))
    print()
    for what, path in written:
        print(f"  {what}: {path}")
    if key is None:
        print(f"\nNext: open a pull request with {target.relative_to(board.parent)} and put {pred} where the "
              "maintainers can fetch it; they verify it with the board's key (the README's Submitting section), "
              "which makes the row verified.")
    return 0
