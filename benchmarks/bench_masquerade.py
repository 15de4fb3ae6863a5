"""Masquerade: frames/s of each pipeline stage and seconds per clip of the whole pipeline, on CPU.

Runs the pipeline over the clips of a split (default the embedded sim-h2r/tiny), in both modes:
``masquerade`` (MediaPipe hands, keypoint masks, default light) and ``masquerade-gt-pose`` (the
split's keypoints and masks, light fitted on the hand). The stage timings come from the pipeline's
own clock (``PipelineOutput.timings``); the first clip of each mode is a warm-up (world compile,
MediaPipe graph, GL context) and is reported apart.

    .venv/bin/python benchmarks/bench_masquerade.py
    .venv/bin/python benchmarks/bench_masquerade.py --split sim-epic/tiny --threads 1 --json
"""

from __future__ import annotations

import argparse
import json
import os
import time

STAGES = ("hands", "segment", "inpaint", "retarget", "light", "track", "render")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--split", default="sim-h2r/tiny")
    parser.add_argument("--limit", type=int, default=4)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    os.environ["OMP_NUM_THREADS"] = str(args.threads)
    import torch

    torch.set_num_threads(args.threads)
    from h2r_bench.baselines.masquerade.pipeline import Pipeline, PipelineConfig
    from h2r_bench.dataset.loader import PairedClipLoader
    from h2r_bench.splits import resolve_split

    split = resolve_split(args.split)
    batches = list(PairedClipLoader(split.root, with_labels=True, clip_ids=split.clip_ids[: args.limit]))
    report = {"split": split.name, "clips": len(batches), "threads": args.threads, "modes": {}}
    for mode, config in (("masquerade", PipelineConfig()),
                         ("masquerade-gt-pose", PipelineConfig(hands="gt", segment="gt", light="hand"))):
        pipe = Pipeline(config)
        totals = dict.fromkeys(STAGES, 0.0)
        per_clip, warmup = [], None
        for i, b in enumerate(batches):
            start = time.perf_counter()
            out = pipe(b.human[0].numpy(), b.calibration[0], b.labels[0], b.task[0])
            elapsed = time.perf_counter() - start
            if i == 0:
                warmup = elapsed
                continue
            per_clip.append(elapsed)
            for k in STAGES:
                totals[k] += out.timings.get(k, 0.0)
        frames = 41 * len(per_clip)
        report["modes"][mode] = {
            "warmup_clip_s": round(warmup, 2),
            "s_per_clip": round(sum(per_clip) / max(len(per_clip), 1), 2),
            "stage_fps": {k: round(frames / v, 1) if v > 0 else None for k, v in totals.items()},
        }
    if args.json:
        print(json.dumps(report, indent=2))
        return
    print(f"{report['split']}: {report['clips']} clips (first one is warm-up), {args.threads} thread(s)")
    for mode, r in report["modes"].items():
        stages = ", ".join(f"{k} {v}" for k, v in r["stage_fps"].items())
        print(f"  {mode:<20} {r['s_per_clip']:.2f} s/clip (warm-up {r['warmup_clip_s']:.1f} s); frames/s: {stages}")


if __name__ == "__main__":
    main()
