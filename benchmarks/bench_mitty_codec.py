"""The tiny Mitty's ceiling: how well its latent codec reconstructs a split's robot videos.

Encodes and decodes every robot video of ``--split`` with the codec of ``--weights`` (default: the
shipped tiny checkpoint), prints the mean per-frame PSNR (on [0, 1]), and writes the reconstructions
as a predictions folder, so that the evaluator gives the codec's FVD / PSNR / SSIM: no generated video
can score better than its own codec's reconstruction of the reference.

    $ .venv/bin/python benchmarks/bench_mitty_codec.py --split sim-h2r/test --out runs/bench/mitty-codec
    $ h2r-bench eval --pred runs/bench/mitty-codec/predictions --split sim-h2r/test
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

os.environ.setdefault("HF_HUB_OFFLINE", "1")

import torch  # noqa: E402
from tqdm import tqdm  # noqa: E402

from h2r_bench.baselines.mitty.weights import SHIPPED, load_components  # noqa: E402
from h2r_bench.dataset.loader import PairedClipDataset  # noqa: E402
from h2r_bench.predictions import write_prediction  # noqa: E402
from h2r_bench.splits import resolve_split  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--weights", default=str(SHIPPED), help="Mitty weights dir or trainer output (default: shipped)")
    parser.add_argument("--split", default="sim-h2r/test")
    parser.add_argument("--limit", type=int)
    parser.add_argument("--out", type=Path, required=True, help="writes OUT/predictions/<clip_id>.mp4")
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    codec = load_components(args.weights).codec.eval()
    split = resolve_split(args.split)
    dataset = PairedClipDataset(split.root)
    ids = split.clip_ids[: args.limit] if args.limit else split.clip_ids
    psnrs, seconds = [], 0.0
    for clip_id in tqdm(ids, desc="codec round trip"):
        robot = torch.from_numpy(dataset.video(clip_id))[None]
        t0 = time.perf_counter()
        recon = codec.decode(codec.encode(robot))
        seconds += time.perf_counter() - t0
        mse = ((recon.float() - robot.float()) / 255).pow(2).mean(dim=(2, 3, 4)).clamp_min(1e-10)
        psnrs.append((10 * torch.log10(1 / mse)).mean().item())
        write_prediction(args.out / "predictions", clip_id, recon[0].numpy())
    print(f"codec {codec.config.get('fitted_on', '')}: {len(ids)} robot videos of {split.name}, "
          f"PSNR {sum(psnrs) / len(psnrs):.2f} dB (min {min(psnrs):.2f}, max {max(psnrs):.2f}), "
          f"encode+decode {seconds / len(ids):.2f} s/clip ({args.threads} thread)")
    print(f"evaluate: h2r-bench eval --pred {args.out / 'predictions'} --split {split.name}")


if __name__ == "__main__":
    main()
