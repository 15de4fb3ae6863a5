"""Choose tiny Mitty's sampler settings on the clips its training held out (never on a test split).

A run trained with ``--holdout N`` left the first N clips of its split out of training (recorded in its
``mitty.json``, ``training.splits[].held_out``). This runs ``h2r-bench run --model mitty`` on exactly those clips
for each sampler setting (steps x flow shift x guidance), beside copy-human and first-frame on the same clips,
and prints one table: the settings with the best FVD there become the checkpoint's defaults.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/mitty_sampler.py --weights runs/train/mitty-tiny2 --steps 1 2 4 10
"""

from __future__ import annotations

import argparse
import itertools
import json
import subprocess
import sys
from pathlib import Path

H2R = [sys.executable, "-m", "h2r_bench.cli"]
SHOWN = ("fvd", "psnr", "ssim", "motion_similarity", "dynamic_degree", "trajectory_error_cm", "embodiment")


def held_out(weights: Path) -> tuple[str, int]:
    from h2r_bench.baselines.mitty.weights import load_components

    training = load_components(weights).config.training
    (split,) = training["splits"]
    if not split.get("held_out"):
        sys.exit(f"{weights}: trained without --holdout; nothing to choose the settings on")
    return split["name"], len(split["held_out"])


def run(out: Path, model: str, split: str, limit: int, mode: str, args: list[str]) -> dict:
    if not (out / "metrics.json").is_file():
        cmd = [*H2R, "run", "--model", model, "--split", split, "--limit", str(limit), "--mode", mode, "--out", str(out),
               "--no-progress", *args]
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    return json.loads((out / "metrics.json").read_text())["aggregates"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--weights", type=Path, required=True, help="a trainer output folder (its latest checkpoint)")
    parser.add_argument("--steps", type=int, nargs="+", default=[1, 2, 4, 10])
    parser.add_argument("--shift", type=float, nargs="+", default=[5.0])
    parser.add_argument("--guidance", type=float, nargs="+", default=[1.0])
    parser.add_argument("--modes", nargs="+", default=["h2r", "hi2r"])
    parser.add_argument("--out", type=Path, default=Path("runs/mitty-sampler"))
    parser.add_argument("--split", help="another split's first clips instead of the held-out ones (a smoke test only: "
                                        "a choice made there is not a held-out choice)")
    parser.add_argument("--limit", type=int, help="only the first N clips")
    args = parser.parse_args()
    from h2r_bench.baselines.mitty.weights import resolve_weights
    from h2r_bench.metrics import METRICS

    ckpt = resolve_weights(args.weights)
    split, n = (args.split, args.limit or 1) if args.split else held_out(ckpt)
    n = min(n, args.limit or n)
    print(f"{ckpt}: choosing on the {n} clips of {split}" + ("" if args.split else " it held out") + "\n")
    print("| videos | mode | " + " | ".join(METRICS[k].header for k in SHOWN) + " |")
    print("|---|---|" + "---:|" * len(SHOWN))
    tag = split.replace("/", "_")
    rows = [("copy-human", "h2r", []), ("first-frame", "hi2r", [])]
    for model, mode, extra in rows:
        if mode in args.modes:
            agg = run(args.out / tag / f"{model}-{mode}", model, split, n, mode, extra)
            print(f"| {model} | {mode} | " + " | ".join(METRICS[k].format((agg.get(k) or {}).get("value")) for k in SHOWN) + " |")
    for mode, steps, shift, guidance in itertools.product(args.modes, args.steps, args.shift, args.guidance):
        extra = ["--model-arg", f"weights={args.weights}", "--model-arg", f"steps={steps}", "--model-arg", f"shift={shift}",
                 "--model-arg", f"guidance={guidance}"]
        name = f"{ckpt.name}-s{steps}-f{shift:g}-g{guidance:g}-{mode}"
        agg = run(args.out / tag / name, "mitty", split, n, mode, extra)
        label = f"mitty steps {steps}, shift {shift:g}, guidance {guidance:g}"
        print(f"| {label} | {mode} | " + " | ".join(METRICS[k].format((agg.get(k) or {}).get("value")) for k in SHOWN) + " |",
              flush=True)


if __name__ == "__main__":
    main()
