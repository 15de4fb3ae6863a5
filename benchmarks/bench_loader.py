"""Clip decode throughput: h2r-bench's loader vs plain PyAV vs ``LeRobotDataset.__getitem__``.

Writes a split of synthetic moving-disc clips (``h2r_bench.synthetic``) with the dataset layer, then
decodes the same frames in one run, interleaved ``--repeats`` times: plain PyAV (``av.open``,
``decode``, ``to_ndarray("rgb24")`` per frame, nothing kept), the same plus copying each clip's
frames into one ``(41, H, W, 3)`` array (what any clip loader must hand over), and h2r-bench's
``PairedClipLoader``. It prints the median frames/s and ratios (the machines are shared: compare the
ratios, not the absolute numbers), wall and process CPU time.

    $ .venv/bin/python benchmarks/bench_loader.py --clips 16 --repeats 5
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from pathlib import Path

import av
import numpy as np

os.environ.setdefault("HF_HUB_OFFLINE", "1")


from h2r_bench.dataset.layout import VIDEO_KEYS  # noqa: E402
from h2r_bench.dataset.loader import PairedClipLoader  # noqa: E402
from h2r_bench.dataset.writer import write_paired_dataset  # noqa: E402
from h2r_bench.synthetic import synthetic_clips  # noqa: E402


def plain_pyav(files: list[Path], clip_frames: int | None = None) -> int:
    """Frames decoded by PyAV alone; with ``clip_frames`` also copied into one array per clip."""
    n = 0
    for path in files:
        with av.open(str(path)) as container:
            stream = container.streams.video[0]
            stream.thread_type = "AUTO"
            clip = None
            for frame in container.decode(stream):
                rgb = frame.to_ndarray(format="rgb24")
                if clip_frames:
                    if n % clip_frames == 0:
                        clip = np.empty((clip_frames, *rgb.shape), np.uint8)
                    clip[n % clip_frames] = rgb
                n += 1
    return n


def _timed(fn) -> tuple[float, float, int]:
    w0, c0 = time.perf_counter(), time.process_time()
    n = fn()
    return time.perf_counter() - w0, time.process_time() - c0, n


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--clips", type=int, default=16)
    parser.add_argument("--batch-size", type=int, default=1)
    parser.add_argument("--getitem-frames", type=int, default=246, help="frames read through LeRobotDataset (slow)")
    parser.add_argument("--repeats", type=int, default=5, help="interleaved rounds (the median is reported)")
    args = parser.parse_args()

    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp) / "split"
        write_paired_dataset(root, synthetic_clips(args.clips), "bench/loader", progress=False)
        files = sorted((root / "videos").rglob("*.mp4"))
        frames_total = args.clips * 41 * len(VIDEO_KEYS)

        runs = {"pyav": [], "pyav+clip": [], "loader": []}
        fns = {
            "pyav": lambda: plain_pyav(files),
            "pyav+clip": lambda: plain_pyav(files, 41),
            "loader": lambda: sum(b.human.shape[0] * b.human.shape[1] * 2
                                  for b in PairedClipLoader(root, batch_size=args.batch_size)),
        }
        for _ in range(args.repeats):  # interleaved
            for name, fn in fns.items():
                wall, cpu, n = _timed(fn)
                assert n == frames_total, (name, n, frames_total)
                runs[name].append((n / wall, n / cpu))

        from lerobot.datasets.lerobot_dataset import LeRobotDataset

        ds = LeRobotDataset("bench/loader", root=root, video_backend="pyav")
        count = min(args.getitem_frames, len(ds))
        t0 = time.perf_counter()
        for i in range(count):
            ds[i]
        getitem_s = time.perf_counter() - t0

    med = {k: (statistics.median(w for w, _ in v), statistics.median(c for _, c in v)) for k, v in runs.items()}
    getitem_fps = 2 * count / getitem_s
    print(f"{args.clips} clips x 41 frames x 2 cameras, 416x224 AV1 (lerobot defaults), median of {args.repeats} "
          f"interleaved rounds; load {'/'.join(f'{x:.1f}' for x in os.getloadavg())}")
    print(f"  {'':34} {'frames/s (wall)':>16} {'x PyAV':>7} {'frames/CPU-s':>13} {'x PyAV':>7}")
    for name, label in (("pyav", "plain PyAV, sequential"), ("pyav+clip", "plain PyAV + copy into clip arrays"),
                        ("loader", f"h2r-bench PairedClipLoader, B={args.batch_size}")):
        wall, cpu = med[name]
        print(f"  {label:34} {wall:16.0f} {wall / med['pyav'][0]:7.2f} {cpu:13.0f} {cpu / med['pyav'][1]:7.2f}")
    print(f"  {'LeRobotDataset.__getitem__':34} {getitem_fps:16.0f} {getitem_fps / med['pyav'][0]:7.3f}   ({count} items)")
    print(f"  loader / __getitem__: {med['loader'][0] / getitem_fps:.1f} x")
    print("  per-round ratios loader / PyAV (wall):",
          " ".join(f"{lw / pw:.2f}" for (lw, _), (pw, _) in zip(runs["loader"], runs["pyav"])))


if __name__ == "__main__":
    main()
