"""Clip decode throughput: h2r-bench's loader vs plain PyAV vs ``LeRobotDataset.__getitem__``.

Writes a split of synthetic moving-disc clips (``h2r_bench.synthetic``) with the dataset layer, then decodes the same
frames three ways in one run and prints frames/s and ratios (the machines are shared: compare the
ratios, not the absolute numbers).

    $ .venv/bin/python benchmarks/bench_loader.py --clips 16
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

os.environ.setdefault("HF_HUB_OFFLINE", "1")


from h2r_bench.dataset.layout import VIDEO_KEYS  # noqa: E402
from h2r_bench.dataset.loader import PairedClipLoader  # noqa: E402
from h2r_bench.dataset.writer import write_paired_dataset  # noqa: E402
from h2r_bench.synthetic import synthetic_clips  # noqa: E402
from h2r_bench.video import iter_frames  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--clips", type=int, default=16)
    parser.add_argument("--batch-size", type=int, default=1)
    parser.add_argument("--getitem-frames", type=int, default=246, help="frames read through LeRobotDataset (slow)")
    args = parser.parse_args()

    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp) / "split"
        write_paired_dataset(root, synthetic_clips(args.clips), "bench/loader", progress=False)
        files = sorted((root / "videos").rglob("*.mp4"))
        frames_total = args.clips * 41 * len(VIDEO_KEYS)

        t0 = time.perf_counter()
        n_pyav = sum(1 for f in files for _ in iter_frames(f))
        pyav_s = time.perf_counter() - t0

        t0 = time.perf_counter()
        n_loader = sum(b.human.shape[0] * b.human.shape[1] * 2 for b in PairedClipLoader(root, batch_size=args.batch_size))
        loader_s = time.perf_counter() - t0

        from lerobot.datasets.lerobot_dataset import LeRobotDataset

        ds = LeRobotDataset("bench/loader", root=root, video_backend="pyav")
        count = min(args.getitem_frames, len(ds))
        t0 = time.perf_counter()
        for i in range(count):
            ds[i]
        getitem_s = time.perf_counter() - t0

    assert n_pyav == frames_total == n_loader, (n_pyav, n_loader, frames_total)
    pyav_fps, loader_fps, getitem_fps = n_pyav / pyav_s, n_loader / loader_s, 2 * count / getitem_s
    print(f"{args.clips} clips x 41 frames x 2 cameras, 416x224 AV1 (lerobot defaults)")
    print(f"  plain PyAV, sequential          {pyav_fps:8.0f} frames/s")
    print(f"  h2r-bench PairedClipLoader, B={args.batch_size} {loader_fps:8.0f} frames/s   ({loader_fps / pyav_fps:.2f} x PyAV)")
    print(f"  LeRobotDataset.__getitem__      {getitem_fps:8.0f} frames/s   ({getitem_fps / pyav_fps:.3f} x PyAV, "
          f"{count} items)")
    print(f"  loader / __getitem__            {loader_fps / getitem_fps:8.1f} x")


if __name__ == "__main__":
    main()
