"""``h2r-bench eval``: score a folder of ``<clip_id>.mp4`` predictions against a split.

    $ h2r-bench eval --pred runs/mine/predictions --split sim-h2r/tiny --out runs/mine
    $ h2r-bench eval --pred preds/ --split /data/my-split --resample      # conform fps / length / size
    $ h2r-bench eval --pred preds/ --split h2r/test --clip-weights ~/weights/clip-vit-b32 --human-scores scores.csv
    $ HF_HUB_OFFLINE=1 h2r-bench eval --pred preds/ --split sim-h2r/tiny    # CLIP from the HF cache only
    $ h2r-bench eval --pred preds12/ --split sim-h2r/test --limit 12                 # only the first 12 clips
"""

from __future__ import annotations

import argparse
from pathlib import Path


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("eval", help="evaluate a folder of predictions against a split", description=__doc__,
                                   formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--pred", type=Path, required=True, help="folder of <clip_id>.mp4 predictions")
    parser.add_argument("--split", required=True, help="split name (e.g. sim-h2r/tiny) or path of a split root")
    parser.add_argument("--out", type=Path, help="where metrics.json goes (default: the --pred folder's parent); "
                        "an existing metrics.json is replaced only with --force")
    parser.add_argument("--force", action="store_true", help="replace an existing metrics.json in --out")
    parser.add_argument("--mode", choices=("h2r", "hi2r"), help="mode the predictions were made in (recorded)")
    parser.add_argument("--name", help="model name recorded in metrics.json (default: the name of the --pred folder's "
                        "parent, e.g. `mine` for runs/mine/predictions)")
    parser.add_argument("--limit", type=int, help="only the first N clips of the split (as `run --limit`)")
    parser.add_argument("--resample", action="store_true",
                        help="conform predictions of another length, fps or size (by timestamps: a video must last "
                        "the clip's 5 s)")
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
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from h2r_bench.checks import MAX_BOOTSTRAP, at_least, enough_clips_for_fvd, writable_folder
    from h2r_bench.cli.run import summary
    from h2r_bench.errors import ArgumentError
    from h2r_bench.evaluate import EvalConfig, evaluate
    from h2r_bench.results import METRICS_FILE, write_metrics
    from h2r_bench.splits import resolve_split

    at_least("--bootstrap", args.bootstrap, 1, maximum=MAX_BOOTSTRAP)
    at_least("--seed", args.seed, 0, maximum=2**32 - 1)
    out = args.out or args.pred.resolve().parent
    writable_folder(out)
    if (out / METRICS_FILE).exists() and not args.force:
        raise ArgumentError(f"{out / METRICS_FILE}: already exists (a run's results?); pass --force to replace it "
                            "or --out to write elsewhere")
    name = args.name or args.pred.resolve().parent.name
    split = resolve_split(args.split)
    split.require_robot("evaluate against")
    if args.limit is not None:
        at_least("--limit", args.limit, 1)
    clip_ids = split.clip_ids[: args.limit] if args.limit else None
    enough_clips_for_fvd(len(clip_ids or split.clip_ids), split.name)
    config = EvalConfig(resample=args.resample, cache_dir=args.cache_dir, clip_weights=args.clip_weights,
                        dreamsim_weights=args.dreamsim_weights, human_scores=args.human_scores,
                        bootstrap_samples=args.bootstrap, seed=args.seed, device=args.device)
    result = evaluate(args.pred, split, config=config, mode=args.mode, clip_ids=clip_ids,
                      model_info={"name": name, "description": f"predictions in {args.pred}", "weights": None})
    path = write_metrics(result, out)
    print(summary(result))
    print(f"\nwrote {path}")
    return 0
