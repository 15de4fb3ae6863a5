r"""`h2r-bench eval`: score a folder of <clip_id>.mp4 predictions against a split; write the leaderboard entry.

    $ h2r-bench eval --pred mine/predictions --split sim-h2r/test --mode hi2r --name my-model \
        --url https://my.page --paper https://arxiv.org/abs/0000.00000 --params 5B --notes "8 x A100, 20 steps"
    $ h2r-bench eval --pred preds/ --split /data/my-split --resample      # conform fps / length / size
    $ h2r-bench eval --pred preds/ --split h2r/test --clip-weights ~/weights/clip-vit-b32 --human-scores scores.csv
    $ HF_HUB_OFFLINE=1 h2r-bench eval --pred preds/ --split sim-h2r/tiny    # CLIP from the HF cache only
    $ h2r-bench eval --pred preds12/ --split sim-h2r/test --limit 12                 # only the first 12 clips

    $ h2r-bench eval --pred mine/predictions --split sim-h2r/test --name my-model --execute   # + exec SR (sim)

Writes OUT/metrics.json, OUT/per_clip.jsonl and OUT/submission.json (the method from --name, --url, --paper,
--params, --notes; the clips' I3D features), which `h2r-bench leaderboard validate` accepts and
`h2r-bench leaderboard verify --pred` recomputes. `h2r-bench data clips SPLIT` lists the clip ids to generate.
"""

from __future__ import annotations

import argparse
from pathlib import Path


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("eval", help="evaluate a folder of predictions; write metrics.json and submission.json",
                                   description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--pred", type=Path, required=True, help="folder of <clip_id>.mp4 predictions")
    parser.add_argument("--split", required=True, help="split name (e.g. sim-h2r/tiny) or path of a split root")
    parser.add_argument("--out", type=Path, help="where metrics.json and submission.json go (default: the --pred "
                        "folder's parent); existing ones are replaced only with --force")
    parser.add_argument("--force", action="store_true", help="replace an existing metrics.json / submission.json in --out")
    parser.add_argument("--mode", choices=("h2r", "hi2r"), default="h2r",
                        help="mode the predictions were made in: h2r (human video + text) or hi2r (also the first robot "
                        "frame); default h2r")
    add_method_options(parser)
    parser.add_argument("--limit", type=int, help="only the first N clips of the split (as `run --limit`; FVD is n/a "
                        "with 1)")
    parser.add_argument("--resample", action="store_true",
                        help="conform predictions of another length, fps or size (by timestamps: a video's frames "
                        "must span the clip's 5 s, e.g. 41 frames at 8 fps or 151 at 30 fps)")
    parser.add_argument("--clip-weights", metavar="ID_OR_DIR",
                        help="CLIP for embodiment consistency: a Hugging Face hub id (default openai/clip-vit-base-patch32, "
                        "fetched into the HF cache on first use) or a local directory; `off` leaves CLIP out")
    parser.add_argument("--dreamsim-weights", metavar="DIR",
                        help="DreamSim's cache directory (default <cache home>/weights/dreamsim; dreamsim fetches its "
                        "weights there when it can); `off` leaves DreamSim out")
    parser.add_argument("--human-scores", type=Path,
                        help="CSV/JSON of clip_id -> human embodiment score in [0, 1], or an expert-study scores "
                        "file (`h2r-bench study score`: SR, preference and per-clip human scores)")
    parser.add_argument("--cache-dir", type=Path, help="I3D feature cache (default ~/.cache/h2r-bench/features)")
    parser.add_argument("--bootstrap", type=int, default=1000, help="bootstrap resamples per metric (default 1000)")
    parser.add_argument("--seed", type=int, default=0, help="bootstrap seed (default 0)")
    parser.add_argument("--device", default="cpu", help="torch device for I3D and CLIP (default cpu)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument("--execute", action="store_true",
                        help="also execute the predictions in H2R-Kitchen-v0 (sim splits): exec SR and exec progress in "
                        "metrics.json and submission.json (`h2r-bench execute`)")
    from h2r_bench.cli.execute import add_options

    add_options(parser)
    parser.set_defaults(func=run)


def add_method_options(parser: argparse.ArgumentParser) -> None:
    """The method's description on the board (`--name` and the rest), as `eval` takes them."""
    parser.add_argument("--name", help="the method's name on the leaderboard (default: the name of the --pred folder's "
                        "parent, e.g. `mine` for runs/mine/predictions)")
    parser.add_argument("--description", help="one line on the method (default: the name)")
    parser.add_argument("--url", help="the method's page (http or https)")
    parser.add_argument("--paper", help="the paper's URL (http or https)")
    parser.add_argument("--params", help="the model's size as you state it, e.g. 5B or 1.84M")
    parser.add_argument("--notes", help="what a reader should know (hardware, training data, sampler settings)")
    parser.add_argument("--authors", help="comma-separated author names")


def method_from(args: argparse.Namespace, name: str) -> dict:
    """The submission's ``method`` from the flags; each text is checked like the board checks it (one line)."""
    from h2r_bench.errors import ArgumentError
    from h2r_bench.text import bad_text, check_name

    for flag in ("url", "paper"):
        value = getattr(args, flag)
        if value is not None and (not value.startswith(("http://", "https://")) or any(c in value for c in " <>\"'`")):
            raise ArgumentError(f"--{flag} {value!r}: must be an http(s) URL without spaces, quotes or angle brackets")
    for flag in ("description", "notes"):
        value = getattr(args, flag)
        why = None if value is None else bad_text(value)
        if why:
            raise ArgumentError(f"--{flag}: {why}")
    authors = [check_name(a, "--authors") for a in args.authors.split(",")] if args.authors else None
    return {"name": check_name(name, "--name"), "description": args.description or name, "url": args.url,
            "authors": authors, "baseline": False, "paper": args.paper,
            "params": check_name(args.params, "--params") if args.params else None, "notes": args.notes}


def run(args: argparse.Namespace) -> int:
    from h2r_bench.checks import MAX_BOOTSTRAP, at_least, writable_folder
    from h2r_bench.cli.run import summary
    from h2r_bench.errors import ArgumentError
    from h2r_bench.evaluate import EvalConfig, evaluate
    from h2r_bench.leaderboard.submission import make_submission, write_submission
    from h2r_bench.results import METRICS_FILE, write_metrics
    from h2r_bench.splits import resolve_split

    at_least("--bootstrap", args.bootstrap, 1, maximum=MAX_BOOTSTRAP)
    at_least("--seed", args.seed, 0, maximum=2**32 - 1)
    at_least("--limit", args.limit, 1)
    out = args.out or args.pred.resolve().parent
    writable_folder(out)
    for existing in (METRICS_FILE, SUBMISSION_FILE):
        if (out / existing).exists() and not args.force:
            raise ArgumentError(f"{out / existing}: already exists (a run's results?); pass --force to replace it "
                                "or --out to write elsewhere")
    method = method_from(args, args.name or args.pred.resolve().parent.name)
    split = resolve_split(args.split)
    split.require_robot("evaluate against")
    if args.execute:  # fail before evaluating anything
        from h2r_bench.policy.execute import prepare

        prepare(args.split, args.estimator)
    clip_ids = split.clip_ids[: args.limit] if args.limit else None
    config = EvalConfig(resample=args.resample, cache_dir=args.cache_dir, clip_weights=args.clip_weights,
                        dreamsim_weights=args.dreamsim_weights, human_scores=args.human_scores,
                        bootstrap_samples=args.bootstrap, seed=args.seed, device=args.device,
                        progress=not args.no_progress)
    result = evaluate(args.pred, split, config=config, mode=args.mode, clip_ids=clip_ids,
                      model_info={"name": method["name"], "description": method["description"], "weights": None})
    result["run"] = {"tool": "h2r-bench eval", "model": method["name"], "split": split.name,
                     "manifest_hash": split.manifest_hash, "mode": args.mode, "seed": args.seed, "limit": args.limit}
    done = None
    if args.execute:  # the same videos in the simulator; their numbers join this evaluation before anything is written
        from h2r_bench.policy.execute import add_execution, execute

        done = execute(args.pred, args.split, out, estimator_path=args.estimator,
                       resample=args.resample or args.exec_resample, limit=args.limit, seed=args.seed,
                       progress=not args.no_progress, merge=False)
        add_execution(result, done["rows"], done)
    path = write_metrics(result, out)
    submission = write_submission(make_submission(result, method), out / SUBMISSION_FILE)
    print(summary(result))
    if done is not None:
        from h2r_bench.cli.execute import summary_line

        print(summary_line(done))
    print(f"\nwrote {path} and {submission}" + (" (with exec SR and exec progress)" if done else ""))
    if args.limit and args.limit < len(split.clip_ids):
        print(f"(--limit {args.limit}: the board takes only all {len(split.clip_ids)} clips of {split.name})")
    else:
        print(f"next: h2r-bench leaderboard validate {submission}")
    return 0


SUBMISSION_FILE = "submission.json"
