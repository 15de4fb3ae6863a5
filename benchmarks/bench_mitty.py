"""Seconds per clip of the Mitty adapter on CPU, both modes (the shipped tiny checkpoint by default).

Loads the model once, then generates ``--clips`` clips of ``--split`` in ``h2r`` and in ``hi2r`` mode and
prints seconds per clip (sampling + codec; no evaluation), the sampler settings and the thread count.
The machines are shared: compare figures from one run.

    $ OMP_NUM_THREADS=1 .venv/bin/python benchmarks/bench_mitty.py --clips 2
    $ .venv/bin/python benchmarks/bench_mitty.py --weights runs/train/mitty-tiny --steps 20 --threads 2
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("HF_HUB_OFFLINE", "1")

import torch  # noqa: E402

from h2r_bench.dataset.loader import PairedClipLoader  # noqa: E402
from h2r_bench.models import ModelInput, load_model  # noqa: E402
from h2r_bench.splits import resolve_split  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--weights", help="Mitty weights (default: the shipped tiny checkpoint)")
    parser.add_argument("--split", default="sim-h2r/tiny")
    parser.add_argument("--clips", type=int, default=2)
    parser.add_argument("--steps", type=int, help="sampling steps (default: the checkpoint's)")
    parser.add_argument("--guidance", type=float, help="guidance (default: the checkpoint's)")
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    options = {k: v for k, v in (("weights", args.weights), ("steps", args.steps), ("guidance", args.guidance)) if v is not None}
    t0 = time.perf_counter()
    model = load_model("mitty", **options)
    load_s = time.perf_counter() - t0
    checkpoint = model.info()["checkpoint"]  # info()["weights"] is the one-line statement the board reads
    sampler = checkpoint["sampler"]
    print(f"mitty ({checkpoint['source']}): loaded in {load_s:.1f} s; steps {sampler['steps']}, "
          f"guidance {sampler['guidance']}, {args.threads} thread(s), {args.clips} clips of {args.split}")
    split = resolve_split(args.split)
    batches = list(PairedClipLoader(split.root, batch_size=1, clip_ids=split.clip_ids[: args.clips]))
    for mode in ("h2r", "hi2r"):
        times = []
        for i, batch in enumerate(batches):
            inputs = ModelInput.from_batch(batch, mode, seeds=[i])
            t0 = time.perf_counter()
            model.check_output(model.generate(inputs), inputs)
            times.append(time.perf_counter() - t0)
        print(f"  {mode:5s} {sum(times) / len(times):6.2f} s/clip (min {min(times):.2f}, max {max(times):.2f})")


if __name__ == "__main__":
    main()
