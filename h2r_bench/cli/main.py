"""Entry point of ``h2r-bench``: one small module per verb, each with ``register(subparsers)``.

Heavy imports (torch, lerobot, robosuite) happen inside the verbs, so ``--help`` is instant.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys

from h2r_bench.errors import H2RError

# Verb modules under h2r_bench.cli, in the order `--help` lists them.
VERBS = (
    "splits",
    "models",
    "data",
    "run",
    "eval",
    "execute",
    "leaderboard",
    "synth",
    "edit_api",
    "study",
    "train",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="h2r-bench",
        description="Benchmark for Human2Robot video generation: a model sees a human doing a task and "
        "generates the robot doing it in the same scene.",
        epilog="Start with `h2r-bench run --model copy-human` (runs on the embedded tiny split).",
    )
    parser.add_argument("-v", "--verbose", action="store_true", help="log debug messages")
    subparsers = parser.add_subparsers(dest="verb", metavar="VERB", required=True)
    for verb in VERBS:
        try:
            module = importlib.import_module(f"h2r_bench.cli.{verb}")
        except ModuleNotFoundError as err:
            if err.name != f"h2r_bench.cli.{verb}":
                raise
            continue
        module.register(subparsers)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.INFO, format="%(levelname)s %(message)s")
    for noisy in ("OpenGL", "matplotlib", "PIL"):  # their INFO/DEBUG lines are not about the benchmark
        logging.getLogger(noisy).setLevel(logging.WARNING)
    try:
        return int(args.func(args) or 0)
    except H2RError as err:
        print(f"h2r-bench {args.verb}: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        hint = "; rerun with --resume" if args.verb == "run" else ""
        print(f"h2r-bench {args.verb}: interrupted{hint}", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
