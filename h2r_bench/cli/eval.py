"""``h2r-bench eval``: score a folder of ``<clip_id>.mp4`` predictions against a split.

    $ h2r-bench eval --pred runs/mine/predictions --split sim-h2r/tiny --out runs/mine
    $ h2r-bench eval --pred preds/ --split /data/my-split --resample      # conform fps / length / size
    $ h2r-bench eval --pred preds/ --split h2r/test --clip-weights ~/weights/clip-vit-b32 --human-scores scores.csv
"""

from __future__ import annotations

import argparse
from pathlib import Path


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("eval", help="evaluate a folder of predictions against a split", description=__doc__,
                                   formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--pred", type=Path, required=True, help="folder of <clip_id>.mp4 predictions")
    parser.add_argument("--split", required=True, help="split name (e.g. sim-h2r/tiny) or path of a split root")
    parser.add_argument("--out", type=Path, help="where metrics.json goes (default: the --pred folder's parent)")
    parser.add_argument("--mode", choices=("h2r", "hi2r"), help="mode the predictions were made in (recorded)")
    parser.add_argument("--name", help="model name recorded in metrics.json (default: the --pred folder's parent name)")
    parser.add_argument("--resample", action="store_true", help="conform predictions of another length, fps or size")
    parser.add_argument("--clip-weights", type=Path, help="local CLIP model directory (embodiment consistency)")
    parser.add_argument("--dreamsim-weights", type=Path, help="local DreamSim cache directory (embodiment consistency)")
    parser.add_argument("--human-scores", type=Path, help="CSV/JSON of clip_id -> human embodiment score in [0, 1]")
    parser.add_argument("--cache-dir", type=Path, help="I3D feature cache (default ~/.cache/h2r-bench/features)")
    parser.add_argument("--bootstrap", type=int, default=1000, help="bootstrap resamples per metric (default 1000)")
    parser.add_argument("--seed", type=int, default=0, help="bootstrap seed (default 0)")
    parser.add_argument("--device", default="cpu", help="torch device for I3D and CLIP (default cpu)")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from h2r_bench.cli.run import summary
    from h2r_bench.evaluate import EvalConfig, evaluate
    from h2r_bench.results import write_metrics
    from h2r_bench.splits import resolve_split

    split = resolve_split(args.split)
    split.require_robot("evaluate against")
    config = EvalConfig(resample=args.resample, cache_dir=args.cache_dir, clip_weights=args.clip_weights,
                        dreamsim_weights=args.dreamsim_weights, human_scores=args.human_scores,
                        bootstrap_samples=args.bootstrap, seed=args.seed, device=args.device)
    out = args.out or args.pred.resolve().parent
    name = args.name or out.resolve().name
    result = evaluate(args.pred, split, config=config, mode=args.mode,
                      model_info={"name": name, "description": f"predictions in {args.pred}", "weights": None})
    path = write_metrics(result, out)
    print(summary(result))
    print(f"\nwrote {path}")
    return 0
