"""Why the tiny Mitty's samples lose to copy-human: its one-step residual prediction against the sampler's path.

For each clip of a split (default the shipped sim-h2r/tiny): the error of the model's prediction of the residual
x0 (robot minus human latents) from a noised x_t at fixed noise levels, against predicting 0 (= copy-human);
then, along a 10-step Euler path from pure noise with the sampler's shifted sigmas, the error of the residual
predicted at each step. Means of squared errors in normalised latent units, over the clips.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/mitty_denoiser.py [--weights DIR] [--split sim-h2r/tiny]
"""

from __future__ import annotations

import argparse


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--weights", help="Mitty weights or trainer output (default: the shipped checkpoint)")
    parser.add_argument("--split", default="sim-h2r/tiny")
    parser.add_argument("--steps", type=int, default=10)
    args = parser.parse_args()
    import numpy as np
    import torch

    from h2r_bench.baselines.mitty.weights import SHIPPED
    from h2r_bench.baselines.mitty.pipeline import flow_scheduler
    from h2r_bench.baselines.mitty.weights import load_components
    from h2r_bench.dataset.loader import PairedClipDataset
    from h2r_bench.splits import resolve_split

    torch.set_num_threads(1)
    comps = load_components(args.weights or SHIPPED)
    codec, text_encoder, model = comps.codec, comps.text_encoder, comps.transformer.eval()
    ds = PairedClipDataset(resolve_split(args.split).root)
    levels = (0.2, 0.5, 0.8, 0.95)
    fixed, zero, path = {s: [] for s in levels}, [], []
    sched = flow_scheduler(comps.config.flow_shift)
    sched.set_timesteps(args.steps)
    sig = sched.sigmas
    with torch.no_grad():
        for i, cid in enumerate(ds.clip_ids):
            clip = ds.clip(cid)
            human = codec.encode(torch.from_numpy(clip.human)[None])
            x0 = codec.encode(torch.from_numpy(clip.robot)[None]) - human
            text = text_encoder.encode([clip.task])
            gen = torch.Generator().manual_seed(i)
            zero.append(float((x0**2).mean()))
            for s in levels:
                xt = (1 - s) * x0 + s * torch.randn(x0.shape, generator=gen)
                v = model(xt, torch.full((1,), s * 1000.0), text, human, None)
                fixed[s].append(float(((xt - s * v - x0) ** 2).mean()))
            x, errs = torch.randn(x0.shape, generator=gen), []
            for k in range(args.steps):
                v = model(x, torch.full((1,), float(sig[k]) * 1000), text, human, None)
                errs.append(float(((x - sig[k] * v - x0) ** 2).mean()))
                x = x + (sig[k + 1] - sig[k]) * v
            path.append(errs)
    print(f"{args.split}, {len(ds.clip_ids)} clips; predicting 0 (copy-human): {np.mean(zero):.3f}")
    for s in levels:
        print(f"  one-step residual error at sigma {s}: {np.mean(fixed[s]):.3f}")
    means = np.mean(path, axis=0)
    print("  along the sampler's path (sigma: error): " + ", ".join(f"{float(sig[k]):.2f}: {means[k]:.3f}" for k in range(args.steps)))


if __name__ == "__main__":
    main()
