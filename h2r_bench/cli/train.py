"""``h2r-bench train``: train a baseline model (today: Mitty) on a split.

    $ h2r-bench train mitty --split sim-h2r/tiny --max-steps 2 --out runs/train/mitty-smoke
    $ h2r-bench train mitty --split sim-h2r/train --config baselines/mitty/configs/tiny.json --out runs/train/mitty-tiny
    $ h2r-bench train mitty --split sim-h2r/train --config ... --out runs/train/mitty-tiny --resume   # continue
    $ accelerate launch --multi_gpu --num_processes 8 -m h2r_bench.cli train mitty --split h2r/train \\
          --config baselines/mitty/configs/wan-ti2v-5b.json --out runs/train/mitty-5b
    $ h2r-bench run --model mitty --model-arg weights=runs/train/mitty-tiny      # use the latest checkpoint

Checkpoints land in OUT/checkpoints/step-N/ (safetensors weights + optimizer state), the loss curve in
OUT/loss.png and OUT/loss.jsonl.
"""

from __future__ import annotations

import argparse
from pathlib import Path

MODELS = ("mitty",)


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("train", help="train a baseline model (mitty) on a split", description=__doc__,
                                   formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("model", choices=MODELS, help="which model to train")
    parser.add_argument("--split", default="sim-h2r/train",
                        help="split name or root, or several separated by commas: one model on all (default sim-h2r/train)")
    parser.add_argument("--config", type=Path, help="training config JSON (default: the tiny model's, "
                        "baselines/mitty/configs/tiny.json)")
    parser.add_argument("--out", type=Path, required=True, help="output folder (checkpoints, loss curve, latent cache)")
    parser.add_argument("--max-steps", type=int, help="pause after N optimizer steps (continue with --resume); the "
                        "learning-rate schedule is the config's train.max_steps either way")
    parser.add_argument("--holdout", type=int, help="leave the first N clips of each split out of training, to choose "
                        "sampler settings on them (default: the config's train.holdout, 0)")
    parser.add_argument("--resume", action="store_true", help="continue from the latest checkpoint in --out")
    parser.add_argument("--no-progress", action="store_true", help="no progress bars")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from h2r_bench.baselines.mitty.train import train
    from h2r_bench.baselines.mitty.weights import CONFIGS

    from h2r_bench.checks import at_least

    at_least("--max-steps", args.max_steps, 1)
    at_least("--holdout", args.holdout, 0)
    config = args.config or CONFIGS / "tiny.json"
    folder = train(args.split, config, args.out, max_steps=args.max_steps, resume=args.resume, holdout=args.holdout,
                   progress=not args.no_progress)
    print(f"wrote {folder}; use it with: h2r-bench run --model mitty --model-arg weights={args.out}")
    return 0
