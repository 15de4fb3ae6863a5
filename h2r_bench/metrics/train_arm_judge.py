"""Train the arm-appearance judge (:mod:`h2r_bench.metrics.arm_judge`) on sim renders; the one command behind the
shipped ``weights/arm-judge.safetensors``::

    OMP_NUM_THREADS=1 python -m h2r_bench.metrics.train_arm_judge --out h2r_bench/metrics/weights/arm-judge.safetensors

Data: the train splits of both sim rigs (sim-h2r/train, fixed camera; sim-epic/train, egocentric), every 4th
frame of every clip but the last ``--val-clips`` of each split, which are held out. Three kinds of crop, each
the mask box of :func:`~h2r_bench.metrics.arm_judge.mask_box` widened by another 25% of context:
``robot`` (the robot video at the robot's mask), ``human`` (the human video at the human's mask: hand and
forearm) and ``scene`` (the human video at the robot's mask: where the robot should be, without it). The sim
kitchens vary layout, textures, lighting and camera; training adds box jitter (a random 70-100% square of the
context, which also moves the box), brightness, contrast and saturation changes, blur, noise and flips.
A fourth kind, ``junk``, is drawn on the fly: crops that show no image at all (one colour, uniform noise, noise
blurred at a random scale, colour gradients), so that a black, one-colour, flashing or noise video embeds far from
the robot, below even a human hand (without it, such videos scored embodiment 61-67, above copy-human's 61).
Loss: supervised contrastive (Khosla et al. 2020, temperature 0.1) over class-balanced batches, so crops of
one embodiment embed close and of different ones far apart. AdamW, cosine schedule, a fixed number of steps,
one seeded generator: the same file for the same seed and thread count.

Held-out numbers (the arm_similarity of each pairing, in the metric's own form) are printed every
``--eval-every`` steps and stored in the weights' metadata.
"""

from __future__ import annotations

import argparse
import logging
import math
import time
from pathlib import Path

import numpy as np

log = logging.getLogger(__name__)
CONTEXT = 1.25  # stored crops hold this much more than the judged box, for jitter
STORE = 80  # stored crop size, pixels
SPLITS = ("sim-h2r/train", "sim-epic/train")


def _context_box(box, shape):
    x0, y0, x1, y1 = box
    side = int(min((x1 - x0) * CONTEXT, min(shape)))
    cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
    bx0 = int(round(min(max(cx - side / 2, 0), shape[1] - side)))
    by0 = int(round(min(max(cy - side / 2, 0), shape[0] - side)))
    return bx0, by0, bx0 + side, by0 + side


def gather(split_names=SPLITS, val_clips: int = 20, every: int = 4, limit: int | None = None, progress: bool = True):
    """Crops (N, STORE, STORE, 3) uint8, labels (N,), clip index (N,), held-out flag (N,), frame index (N,)."""
    from tqdm import tqdm

    from h2r_bench.dataset.layout import load_extras
    from h2r_bench.dataset.loader import PairedClipDataset
    from h2r_bench.metrics.arm_judge import crop, mask_box
    from h2r_bench.splits import resolve_split

    crops, labels, clips, held, frames = [], [], [], [], []
    clip_no = 0
    for name in split_names:
        split = resolve_split(name)
        ids = split.clip_ids[:limit] if limit else split.clip_ids
        dataset = PairedClipDataset(split.root)
        for i, clip_id in enumerate(tqdm(ids, desc=f"crops of {name}", disable=not progress)):
            clip = dataset.clip(clip_id)
            masks = load_extras(split.root, clip_id, keys=("robot_mask", "human_mask"))
            for t in range(0, len(clip.robot), every):
                for label, video, mask in ((0, clip.robot, masks["robot_mask"][t]), (1, clip.human, masks["human_mask"][t]),
                                           (2, clip.human, masks["robot_mask"][t])):
                    box = mask_box(mask)
                    if box is None:
                        continue
                    crops.append(crop(video[t], _context_box(box, mask.shape), STORE))
                    labels.append(label)
                    clips.append(clip_no)
                    held.append(i >= len(ids) - val_clips)
                    frames.append(t)
            clip_no += 1
    return (np.stack(crops), np.array(labels), np.array(clips), np.array(held), np.array(frames))


def augment(batch, gen, size: int, train: bool = True):
    """uint8 (B, STORE, STORE, 3) -> float (B, size, size, 3) in 0..255: jittered square, colour, blur, noise, flip."""
    import torch
    import torch.nn.functional as F

    x = torch.from_numpy(batch).permute(0, 3, 1, 2).float()
    b = len(x)
    if not train:  # the judged box: the central 1 / CONTEXT of the stored crop
        inner = int(round(STORE / CONTEXT))
        lo = (STORE - inner) // 2
        x = F.interpolate(x[:, :, lo : lo + inner, lo : lo + inner], size=(size, size), mode="area")
        return x.permute(0, 2, 3, 1)
    scale = 0.7 + 0.3 * torch.rand(b, generator=gen)  # side, as a share of the stored context
    side = scale * 2  # in affine_grid's [-1, 1] units
    shift = (torch.rand(b, 2, generator=gen) * 2 - 1) * (1 - scale)[:, None]
    theta = torch.zeros(b, 2, 3)
    theta[:, 0, 0] = theta[:, 1, 1] = side / 2
    theta[:, :, 2] = shift
    flip = torch.rand(b, generator=gen) < 0.5
    theta[flip, 0, 0] *= -1
    grid = F.affine_grid(theta, (b, 3, size, size), align_corners=False)
    x = F.grid_sample(x, grid, mode="bilinear", padding_mode="border", align_corners=False)
    bright = 1 + (torch.rand(b, 1, 1, 1, generator=gen) * 2 - 1) * 0.25
    contrast = 1 + (torch.rand(b, 1, 1, 1, generator=gen) * 2 - 1) * 0.25
    sat = 1 + (torch.rand(b, 1, 1, 1, generator=gen) * 2 - 1) * 0.3
    grey = x.mean(1, keepdim=True)
    x = grey + (x - grey) * sat
    mean = x.mean((1, 2, 3), keepdim=True)
    x = (x - mean) * contrast + mean * bright
    blur = torch.rand(b, generator=gen) < 0.3
    if blur.any():
        k = torch.tensor([1.0, 4.0, 6.0, 4.0, 1.0])
        k = (k[:, None] * k[None]) / 256
        x[blur] = F.conv2d(F.pad(x[blur], (2, 2, 2, 2), mode="replicate"), k.expand(3, 1, 5, 5).contiguous(), groups=3)
    noisy = torch.rand(b, generator=gen) < 0.3
    x[noisy] += torch.randn(x[noisy].shape, generator=gen) * 6
    return x.clamp(0, 255).permute(0, 2, 3, 1)


JUNK = 3  # the label of the synthetic crops that show no image (after robot, human, scene)


def junk_crops(n: int, gen) -> np.ndarray:
    """``n`` synthetic (STORE, STORE, 3) uint8 crops showing no image: one colour, uniform noise, blurred noise or a
    colour gradient, in turn (drawn with the torch generator ``gen``)."""
    import torch
    import torch.nn.functional as F

    out = np.empty((n, STORE, STORE, 3), np.uint8)
    for i in range(n):
        kind = i % 4
        if kind == 0:
            img = torch.rand(3, generator=gen)[:, None, None].expand(3, STORE, STORE) * 255
        elif kind == 1:
            img = torch.rand(3, STORE, STORE, generator=gen) * 255
        elif kind == 2:
            cells = int(torch.randint(2, 20, (1,), generator=gen))
            coarse = torch.rand(1, 3, cells, cells, generator=gen) * 255
            img = F.interpolate(coarse, size=(STORE, STORE), mode="bilinear", align_corners=False)[0]
        else:
            a, b = torch.rand(3, generator=gen) * 255, torch.rand(3, generator=gen) * 255
            ramp = torch.linspace(0, 1, STORE)
            ramp = ramp[None, :] if bool(torch.rand(1, generator=gen) < 0.5) else ramp[:, None]
            img = a[:, None, None] + (b - a)[:, None, None] * ramp.expand(STORE, STORE)[None]
        out[i] = img.clamp(0, 255).round().to(torch.uint8).permute(1, 2, 0).numpy()
    return out


def supcon(z, labels, temperature: float = 0.1):
    """Supervised contrastive loss of unit embeddings ``z`` (B, D) with integer ``labels`` (B,)."""
    import torch

    sim = z @ z.T / temperature
    eye = torch.eye(len(z), dtype=torch.bool)
    sim = sim.masked_fill(eye, -1e9)
    positive = (labels[:, None] == labels[None]) & ~eye
    log_prob = sim - torch.logsumexp(sim, dim=1, keepdim=True)
    return -(log_prob * positive).sum(1).div(positive.sum(1).clamp_min(1)).mean()


def held_out_numbers(net, crops, labels, clips, frames, size: int) -> dict[str, float]:
    """arm_similarity of pairings on held-out clips: the robot against itself two frames later at the same box
    (a good but imperfect robot), the scene without it (copy-human), a human hand, a robot of another clip."""
    import torch

    from h2r_bench.metrics.arm_judge import similarity

    x = augment(crops, None, size, train=False).round().clamp(0, 255).to(torch.uint8).numpy()
    by = {(int(c), int(f), int(l)): i for i, (c, f, l) in enumerate(zip(clips, frames, labels))}
    later, scene, human, other = [], [], [], []
    ids = sorted({int(c) for c in clips})
    for c in ids:
        for f in sorted({int(f) for (cc, f, l) in by if cc == c and l == 0}):
            r = by.get((c, f, 0))
            if (c, f + 4, 0) in by:  # two stored frames apart is 8 protocol frames; use the next stored one
                later.append((by[(c, f + 4, 0)], r))
            if (c, f, 2) in by:
                scene.append((by[(c, f, 2)], r))
            if (c, f, 1) in by:
                human.append((by[(c, f, 1)], r))
            o = ids[(ids.index(c) + 1) % len(ids)]
            if (o, f, 0) in by:
                other.append((by[(o, f, 0)], r))

    def score(pairs):
        if not pairs:
            return float("nan")
        a, b = zip(*pairs)
        return similarity(net, x[list(a)], x[list(b)])

    robots = x[[r for _, r in later]] if later else x[:0]
    size_ = robots.shape[1:3]
    junk = {"black": np.zeros_like(robots), "grey": np.full_like(robots, 128),
            "noise": np.random.default_rng(0).integers(0, 256, robots.shape, dtype=np.uint8)}
    out = {"robot_4_frames_later": score(later), "robot_of_another_clip": score(other),
           "scene_without_robot": score(scene), "human_hand": score(human)}
    for name, frames in junk.items():
        out[f"{name}_crop"] = similarity(net, frames, robots) if len(robots) and size_ else float("nan")
    return out


def train(out: Path, steps: int = 2500, batch: int = 192, lr: float = 2e-3, seed: int = 0, val_clips: int = 20,
          eval_every: int = 500, limit: int | None = None, splits=SPLITS, progress: bool = True) -> Path:
    import torch
    from tqdm import tqdm

    from h2r_bench.metrics.arm_judge import ArmJudgeConfig, build, save

    t0 = time.monotonic()
    crops, labels, clips, held, frames = gather(splits, val_clips, limit=limit, progress=progress)
    log.info("%d crops (%s) from %d clips, %d held out; junk crops drawn per batch", len(crops),
             ", ".join(f"{(labels == k).sum()} {n}" for k, n in enumerate(("robot", "human", "scene"))),
             len(set(clips)), int(held.sum()))
    torch.manual_seed(seed)
    gen = torch.Generator().manual_seed(seed)
    config = ArmJudgeConfig()
    net = build(config)
    opt = torch.optim.AdamW(net.parameters(), lr=lr, weight_decay=1e-4)
    sched = torch.optim.lr_scheduler.LambdaLR(opt, lambda s: min(1.0, (s + 1) / 100) * 0.5 * (1 + math.cos(math.pi * s / steps)))
    train_idx = [np.flatnonzero(~held & (labels == k)) for k in range(3)]
    val = held
    per = batch // 4  # robot, human, scene and junk crops in equal numbers
    history = []
    for step in tqdm(range(1, steps + 1), desc="train arm judge", disable=not progress):
        net.train()
        pick = np.concatenate([idx[torch.randint(len(idx), (per,), generator=gen).numpy()] for idx in train_idx])
        x = augment(np.concatenate([crops[pick], junk_crops(per, gen)]), gen, config.size)
        y = np.concatenate([labels[pick], np.full(per, JUNK)])
        loss = supcon(net(x), torch.from_numpy(y))
        opt.zero_grad()
        loss.backward()
        opt.step()
        sched.step()
        if step % eval_every == 0 or step == steps:
            net.eval()
            numbers = held_out_numbers(net, crops[val], labels[val], clips[val], frames[val], config.size)
            history.append({"step": step, "loss": loss.item(), **numbers})
            log.info("step %d loss %.4f held-out %s", step, loss.item(), {k: round(v, 3) for k, v in numbers.items()})
    record = {"command": f"OMP_NUM_THREADS=1 python -m h2r_bench.metrics.train_arm_judge --steps {steps} --seed {seed}",
              "splits": list(splits), "val_clips_per_split": val_clips, "steps": steps, "batch": batch, "lr": lr,
              "seed": seed, "crops": int(len(crops)), "held_out": history[-1] if history else None, "history": history,
              "threads": torch.get_num_threads(), "seconds": round(time.monotonic() - t0, 1)}
    return save(out, net.eval(), record)


def main(argv: list[str] | None = None) -> int:
    from h2r_bench.metrics.arm_judge import WEIGHTS

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, default=WEIGHTS, help=f"weights file (default {WEIGHTS})")
    parser.add_argument("--steps", type=int, default=2500)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--val-clips", type=int, default=20, help="held-out clips per split (the last ones)")
    parser.add_argument("--limit", type=int, help="only the first N clips of each split (smoke runs)")
    parser.add_argument("--split", action="append", help="a split to train on (repeatable; default both sim train splits)")
    parser.add_argument("--eval-every", type=int, default=500)
    parser.add_argument("--no-progress", action="store_true")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(message)s")
    path = train(args.out, steps=args.steps, seed=args.seed, val_clips=args.val_clips, eval_every=args.eval_every,
                 limit=args.limit, splits=tuple(args.split or SPLITS), progress=not args.no_progress)
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    import sys

    sys.exit(main())
