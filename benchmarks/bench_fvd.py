"""FVD feature throughput on CPU, time outside the I3D forward pass, and peak memory vs clip count.

Synthetic protocol clips (41 frames, 416 x 224, a moving disc over a gradient) are written to mp4
once; then, for each clip count N, a fresh process decodes them one by one (PyAV), extracts I3D
features (bilinear resize to 224, forward), keeps only the features, and computes FVD of the N
features against a perturbed copy (one value; a 200-resample bootstrap is timed at the largest N). Peak RSS comes from
``getrusage`` in that process, so it covers everything the process ever held. Flat peak RSS across
N means the pipeline streams.

    .venv/bin/python benchmarks/bench_fvd.py                  # N = 4, 8, 16
    .venv/bin/python benchmarks/bench_fvd.py --clips 2 4 --threads 1
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np


def synthetic_clip(seed: int, num_frames: int = 41, height: int = 224, width: int = 416) -> np.ndarray:
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:height, 0:width]
    base = np.stack([xx * 255 / width, yy * 255 / height, np.full_like(xx, 60.0)], -1)
    colour, radius = rng.integers(60, 256, size=3), rng.uniform(20, 50)
    x0, y0, vx, vy = rng.uniform(60, 350), rng.uniform(40, 180), *rng.uniform(-4, 4, size=2)
    frames = np.empty((num_frames, height, width, 3), np.uint8)
    for t in range(num_frames):
        frame = base.copy()
        frame[(xx - x0 - vx * t) ** 2 + (yy - y0 - vy * t) ** 2 < radius**2] = colour
        frames[t] = frame.astype(np.uint8)
    return frames


def write_clips(folder: Path, count: int, num_frames: int) -> list[Path]:
    from h2r_bench.video import write_video

    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for i in range(count):
        path = folder / f"clip_{i:03d}.mp4"
        if not path.exists():
            write_video(path, synthetic_clip(i, num_frames), fps=8)
        paths.append(path)
    return paths


def _rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # Linux: KiB


def child(folder: Path, count: int, threads: int | None, bootstrap: int) -> dict:
    """One measurement in this (fresh) process: stream ``count`` clips through the FVD pipeline."""
    import torch

    from h2r_bench.errors import RankDeficientCovarianceWarning
    from h2r_bench.metrics.fvd import I3DFeatureExtractor, fvd_report, preprocess_videos
    from h2r_bench.video import read_video

    if threads:
        torch.set_num_threads(threads)
    warnings.simplefilter("ignore", RankDeficientCovarianceWarning)  # N <= 400 here, by design
    extractor = I3DFeatureExtractor()
    rss_after_load = _rss_mb()
    paths = sorted(folder.glob("clip_*.mp4"))[:count]
    timings = {"decode": 0.0, "resize": 0.0, "forward": 0.0}
    features = []
    num_frames = 0
    start = time.perf_counter()
    with torch.inference_mode():
        for path in paths:
            t0 = time.perf_counter()
            frames, _ = read_video(path)
            num_frames = len(frames)
            t1 = time.perf_counter()
            x = preprocess_videos(torch.from_numpy(frames)[None]).contiguous(memory_format=torch.channels_last_3d)
            t2 = time.perf_counter()
            features.append(extractor.model(x).to(torch.float64).numpy()[0])
            t3 = time.perf_counter()
            timings["decode"] += t1 - t0
            timings["resize"] += t2 - t1
            timings["forward"] += t3 - t2
            del frames, x
    feats = np.stack(features)
    fake = feats + np.random.default_rng(0).normal(0, 0.5, size=feats.shape)
    t4 = time.perf_counter()
    value = fvd_report(feats, fake, num_bootstrap=0).value
    t5 = time.perf_counter()
    if bootstrap:
        fvd_report(feats, fake, num_bootstrap=bootstrap)
    t6 = time.perf_counter()
    return {
        "clips": count,
        "frames": num_frames,
        "threads": torch.get_num_threads(),
        "features_s": t4 - start,
        "fvd_s": t5 - t4,
        "bootstrap_s": t6 - t5 if bootstrap else None,
        "fvd": value,
        "rss_after_load_mb": rss_after_load,
        "peak_rss_mb": _rss_mb(),
        **{f"{k}_s": v for k, v in timings.items()},
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--clips", type=int, nargs="+", default=[4, 8, 16], help="clip counts (each >= 2)")
    parser.add_argument("--frames", type=int, default=41)
    parser.add_argument("--threads", type=int, default=None, help="torch threads (default: torch's choice)")
    parser.add_argument("--workdir", type=Path, default=None, help="where the mp4s go (default: a temp dir)")
    parser.add_argument("--bootstrap", type=int, default=200, help="FVD bootstrap resamples, timed at the largest N")
    parser.add_argument("--child", type=int, default=None, help=argparse.SUPPRESS)
    args = parser.parse_args()

    if min(args.clips) < 2:
        parser.error("--clips: FVD needs at least 2 clips per set")
    if args.child is not None:
        print(json.dumps(child(args.workdir, args.child, args.threads, args.bootstrap)))
        return

    with tempfile.TemporaryDirectory(prefix="bench_fvd_") as tmp:
        folder = args.workdir or Path(tmp)
        t0 = time.perf_counter()
        write_clips(folder, max(args.clips), args.frames)
        elapsed = time.perf_counter() - t0
        print(f"wrote {max(args.clips)} synthetic clips ({args.frames} x 224 x 416) in {elapsed:.1f} s")
        rows = []
        for count in args.clips:
            boot = args.bootstrap if count == max(args.clips) else 0
            cmd = [sys.executable, __file__, "--child", str(count), "--workdir", str(folder), "--bootstrap", str(boot)]
            if args.threads:
                cmd += ["--threads", str(args.threads)]
            proc = subprocess.run(cmd, capture_output=True, text=True)
            if proc.returncode != 0:
                sys.exit(f"measurement with {count} clips failed:\n{proc.stderr}")
            rows.append(json.loads(proc.stdout.strip().splitlines()[-1]))

    print(f"\nFVD features on CPU, {rows[0]['frames']}-frame 416x224 clips, torch threads = {rows[0]['threads']}")
    header = (f"{'clips':>5} {'clips/s':>8} {'I3D s/clip':>10} {'decode s/clip':>13} {'resize s/clip':>13} "
              f"{'outside I3D':>11} {'FVD s':>6} {'RSS@load MB':>11} {'peak RSS MB':>11}")
    print(header)
    print("-" * len(header))
    for r in rows:
        n = r["clips"]
        outside = r["decode_s"] + r["resize_s"] + r["fvd_s"]
        total = r["features_s"] + r["fvd_s"]
        print(f"{n:>5} {n / r['features_s']:>8.3f} {r['forward_s'] / n:>10.3f} {r['decode_s'] / n:>13.3f} "
              f"{r['resize_s'] / n:>13.3f} {100 * outside / total:>10.1f}% {r['fvd_s']:>6.2f} "
              f"{r['rss_after_load_mb']:>11.0f} {r['peak_rss_mb']:>11.0f}")
    print("\n'outside I3D' = (decode + resize + one FVD) / (feature pipeline + one FVD).")
    last = rows[-1]
    if last["bootstrap_s"] is not None and args.bootstrap:
        print(f"FVD bootstrap, {args.bootstrap} resamples of {last['clips']} clips: {last['bootstrap_s']:.1f} s")


if __name__ == "__main__":
    main()
