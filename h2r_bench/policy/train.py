"""Train ``KeypointNet`` on a sim split's robot renders; the targets are the Panda's keypoints projected from
the recorded joint angles, finger opening and camera poses of every frame.

    $ OMP_NUM_THREADS=1 python -m h2r_bench.policy.train --split sim-h2r/train --steps 2400 \\
          --out runs/train/keypointnet-sim-h2r.safetensors

The last ``--val-clips`` clips of the split are held out and scored after every epoch: keypoint pixel
error, and on the first six held-out clips the whole estimator (keypoints, then the kinematic fit)
against the recorded grip site (cm), yaw modulo a half turn (degrees) and opening (mm). Training runs
``--steps`` steps (reproducible for a seed) or, without it, ``--minutes`` of wall time, with a cosine
learning-rate schedule over that budget. The weights,
the config, the split's manifest hash, the camera rig and the held-out scores go into one safetensors
file (written atomically).
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import os
import time
from pathlib import Path

import numpy as np

log = logging.getLogger(__name__)


LABEL_KEYS = ("joint_positions", "gripper", "camera_poses", "eef_pose")


def load_labels(root: Path, clip_ids: list[str]) -> dict[str, np.ndarray]:
    """Per-frame labels of ``clip_ids`` (frames in clip order): the extras in ``LABEL_KEYS``, clip index."""
    from h2r_bench.dataset.layout import load_extras
    from h2r_bench.errors import DatasetError

    out: dict[str, list] = {k: [] for k in LABEL_KEYS + ("clip",)}
    for i, cid in enumerate(clip_ids):
        extras = load_extras(root, cid, keys=LABEL_KEYS)
        missing = [k for k in LABEL_KEYS if k not in extras]
        if missing:
            raise DatasetError(f"{root}: clip {cid} has no {'/'.join(missing)} extras; the estimator trains on sim splits")
        for k in LABEL_KEYS:
            out[k].append(np.asarray(extras[k], dtype=np.float64))
        out["clip"].append(np.full(len(extras["gripper"]), i))
    return {k: np.concatenate(v) for k, v in out.items()}


def split_fovy(local) -> float:
    """The vertical field of view (degrees) all clips of a sim split share (``meta["camera_fovy"]``)."""
    from h2r_bench.dataset.layout import load_clips
    from h2r_bench.errors import DatasetError

    values = {float(r.get("meta", {}).get("camera_fovy", "nan")) for r in load_clips(local.root)}
    if len(values) != 1 or not all(np.isfinite(list(values))):
        raise DatasetError(f"{local.root}: clips need one shared meta.camera_fovy to train an estimator, found {sorted(values)}")
    return values.pop()


def keypoint_targets(labels: dict[str, np.ndarray], kin) -> tuple[np.ndarray, np.ndarray]:
    """Projected keypoints (N, K, 2) full-size pixels and inside-the-frame flags (N, K) of every labelled frame."""
    uv = np.stack([kin.keypoints_2d(q, g, cam) for q, g, cam in
                   zip(labels["joint_positions"], labels["gripper"], labels["camera_poses"])])
    inside = (uv[..., 0] >= 0) & (uv[..., 0] < kin.width) & (uv[..., 1] >= 0) & (uv[..., 1] < kin.height)
    return uv.astype(np.float32), inside


def load_frames(root: Path, config, clip_ids: list[str]):
    """Robot frames (N, 3, h, w) uint8 at the net's size, clips in order."""
    import torch
    from tqdm import tqdm

    from h2r_bench.dataset.loader import PairedClipDataset
    from h2r_bench.policy.net import prepare

    ds = PairedClipDataset(root)
    frames = []
    try:
        for cid in tqdm(clip_ids, desc=f"decoding {root.name}", unit="clip"):
            frames.append((prepare(ds.video(cid), config) * 255).round().to(torch.uint8))
    finally:
        ds.close()
    return torch.cat(frames)


def trajectory_scores(estimator, frames_by_clip, labels: dict[str, np.ndarray]) -> dict[str, float]:
    """Errors of the fitted trajectories against the labels: grip-site cm, yaw degrees (mod a half turn), opening mm."""
    from h2r_bench.policy.estimator import trajectory_of
    from h2r_bench.policy.kinematics import grip_yaws

    pos, yaw, opening = [], [], []
    for i, frames in enumerate(frames_by_clip):
        sel = labels["clip"] == i
        traj = trajectory_of(estimator.fit(frames, labels["camera_poses"][sel]))
        pos.append(np.linalg.norm(traj.pos - labels["eef_pose"][sel, :3], axis=1) * 100)
        yaw_t = grip_yaws(labels["eef_pose"][sel, 3:7])
        yaw.append(np.degrees(np.abs((traj.yaw - yaw_t + np.pi / 2) % np.pi - np.pi / 2)))
        opening.append(np.abs(traj.opening - labels["gripper"][sel]) * 1000)
    pos, yaw, opening = map(np.concatenate, (pos, yaw, opening))
    return {"pos_cm_mean": float(pos.mean()), "pos_cm_p90": float(np.percentile(pos, 90)),
            "yaw_deg_mean": float(yaw.mean()), "opening_mm_mean": float(opening.mean())}


def _augment(x, gen):
    import torch

    b = len(x)
    gain = 1 + 0.2 * (torch.rand(b, 1, 1, 1, generator=gen) - 0.5) * 2
    chan = 1 + 0.05 * (torch.rand(b, 3, 1, 1, generator=gen) - 0.5) * 2
    bias = 0.05 * (torch.rand(b, 1, 1, 1, generator=gen) - 0.5) * 2
    noise = 0.02 * torch.randn(x.shape, generator=gen)
    x = (x * gain * chan + bias + noise).clamp(0, 1)
    blur = torch.rand(b, generator=gen) < 0.3  # generated videos are often softer than renders
    if blur.any():
        from torch.nn import functional as F

        x[blur] = F.avg_pool2d(x[blur], 3, 1, 1, count_include_pad=False)
    return x


def cached_array(cache: Path | None, name: str, key: str, build, mmap: bool = False) -> np.ndarray:
    """``build()``, kept as ``cache/<name>-<sha256(key)[:16]>.npy`` between runs (written atomically); ``mmap``
    maps a cached file read-only instead of loading it."""
    import hashlib

    if cache is None:
        return build()
    path = Path(cache) / f"{name}-{hashlib.sha256(key.encode()).hexdigest()[:16]}.npy"
    if path.is_file():
        return np.load(path, mmap_mode="r" if mmap else None)
    x = build()
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}.npy")
    np.save(tmp, x)
    os.replace(tmp, path)
    return x


def _cached_frames(local, config, clip_ids: list[str], cache: Path | None):
    """Decoded net-sized frames of ``clip_ids`` (a uint8 tensor), cached by manifest, size and ids."""
    import torch

    key = f"{local.manifest_hash}:{config.height}x{config.width}:{','.join(clip_ids)}"
    return torch.from_numpy(cached_array(cache, "frames", key, lambda: load_frames(local.root, config, clip_ids).numpy()))


def add_training_options(parser: argparse.ArgumentParser, batch_size: int) -> None:
    """The options both training commands share."""
    parser.add_argument("--val-clips", type=int, default=20, help="last N clips held out (default 20)")
    parser.add_argument("--batch-size", type=int, default=batch_size)
    parser.add_argument("--lr", type=float, default=2e-3)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--cache", type=Path, help="folder to keep the decoded frames in between runs")
    parser.add_argument("--threads", type=int, default=int(os.environ.get("OMP_NUM_THREADS", "1")))


def keypoint_loss(net, out, uv, inside, sigma_px: float = 4.0):
    """Over in-frame keypoints: |soft-argmax - target| / sigma plus the heatmap's cross-entropy with a Gaussian of
    ``sigma_px`` around the target; over all keypoints: the in-frame logit's binary cross-entropy."""
    import torch
    from torch.nn import functional as F

    h, w = out.log_heat.shape[-2:]
    gx, gy = net.grid(h, w, uv.device)
    dx = (gx.view(1, 1, 1, -1) - uv[..., 0, None, None]) ** 2
    dy = (gy.view(1, 1, -1, 1) - uv[..., 1, None, None]) ** 2
    target = torch.exp(-(dx + dy) / (2 * sigma_px**2))
    target = target / target.sum((-2, -1), keepdim=True).clamp_min(1e-12)
    ce = -(target * out.log_heat).sum((-2, -1))
    l1 = (out.uv - uv).abs().sum(-1) / sigma_px
    m = inside.float()
    per_point = ((l1 + ce) * m).sum() / m.sum().clamp_min(1.0)
    return per_point + F.binary_cross_entropy_with_logits(out.inside, m)


def pixel_scores(net, frames, uv, inside) -> dict[str, float]:
    """Held-out pixel error of in-frame keypoints (full-size px) and the in-frame accuracy."""
    import torch

    net.eval()
    with torch.no_grad():
        outs = [net(frames[i : i + 64].float() / 255) for i in range(0, len(frames), 64)]
    net.train()
    pred = torch.cat([o.uv for o in outs])
    flag = torch.cat([o.inside for o in outs]) > 0
    err = (pred - uv).norm(dim=-1)[inside]
    return {"px_mean": float(err.mean()), "px_median": float(err.median()), "px_p90": float(err.quantile(0.9)),
            "inside_acc": float((flag == inside).float().mean())}


def train(split: str, out: Path, minutes: float | None, val_clips: int, batch_size: int, lr: float, seed: int,
          cache: Path | None = None, steps: int | None = None) -> dict:
    import torch

    from h2r_bench.envs.splits import get_split
    from h2r_bench.policy.estimator import KeypointEstimator, save_weights
    from h2r_bench.policy.kinematics import KEYPOINTS, PandaKinematics
    from h2r_bench.policy.net import KeypointNet, KeypointNetConfig
    from h2r_bench.splits import resolve_split

    torch.manual_seed(seed)
    local = resolve_split(split)
    camera = get_split(local.name).camera
    config = KeypointNetConfig(keypoints=len(KEYPOINTS))
    ids = local.clip_ids
    train_ids, val_ids = ids[: len(ids) - val_clips], ids[len(ids) - val_clips :]
    kin = PandaKinematics(fovy=split_fovy(local))
    x_tr, x_va = _cached_frames(local, config, train_ids, cache), _cached_frames(local, config, val_ids, cache)
    lab_tr, lab_va = load_labels(local.root, train_ids), load_labels(local.root, val_ids)
    uv_tr, in_tr = (torch.from_numpy(a) for a in keypoint_targets(lab_tr, kin))
    uv_va, in_va = (torch.from_numpy(a) for a in keypoint_targets(lab_va, kin))
    log.info("%d training frames, %d held out; %.1f%% of keypoints outside the frame", len(x_tr), len(x_va),
             100 * (1 - in_tr.float().mean().item()))
    net = KeypointNet(config)
    opt = torch.optim.AdamW(net.parameters(), lr=lr, weight_decay=1e-4)
    gen = torch.Generator().manual_seed(seed)
    budget, start, step, epoch, history = (minutes or 0) * 60, time.time(), 0, 0, []
    fit_clips = min(6, len(val_ids))
    val_frames = [x_va[lab_va["clip"] == i] for i in range(fit_clips)]

    def evaluate() -> dict[str, float]:
        scores = pixel_scores(net, x_va, uv_va, in_va)
        net.eval()
        estimator = KeypointEstimator(net, {"camera": camera}, kinematics=kin)
        scores.update(trajectory_scores(estimator, val_frames, lab_va))
        net.train()
        return scores

    done = False
    while not done:
        epoch += 1
        order = torch.randperm(len(x_tr), generator=gen)
        for i in range(0, len(order) - batch_size + 1, batch_size):
            elapsed = time.time() - start
            progress = step / steps if steps else elapsed / budget
            if progress >= 1:
                done = True
                break
            for group in opt.param_groups:
                group["lr"] = lr * 0.5 * (1 + math.cos(math.pi * progress))
            idx = order[i : i + batch_size]
            loss = keypoint_loss(net, net(_augment(x_tr[idx].float() / 255, gen)), uv_tr[idx], in_tr[idx])
            opt.zero_grad()
            loss.backward()
            opt.step()
            step += 1
            if step % 50 == 0:
                log.info("epoch %d step %d %.0fs loss %.4f", epoch, step, elapsed, loss.item())
        done = done or bool(steps and step >= steps)  # the last step closed an epoch: no second evaluation
        val = evaluate()
        history.append({"epoch": epoch, "step": step, "seconds": round(time.time() - start), **val})
        log.info("epoch %d held-out %s", epoch, json.dumps(val))
        meta = {"split": local.name, "manifest_hash": local.manifest_hash, "camera": camera, "keypoints": list(KEYPOINTS),
                "train_clips": len(train_ids), "val_clips": len(val_ids), "steps": step, "epochs": epoch, "minutes": minutes,
                "batch_size": batch_size, "lr": lr, "seed": seed, "val": val, "history": history,
                "command": f"OMP_NUM_THREADS=1 python -m h2r_bench.policy.train --split {split} "
                           + (f"--steps {steps} " if steps else f"--minutes {minutes} ")
                           + f"--val-clips {val_clips} --batch-size {batch_size} --lr {lr} --seed {seed} --out {out}"}
        save_weights(out, {"keypoints": net}, meta)  # after every epoch: a stopped run leaves its last epoch
    return meta


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m h2r_bench.policy.train", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--split", default="sim-h2r/train", help="sim split with eef_pose/gripper extras")
    parser.add_argument("--out", type=Path, required=True, help="safetensors file to write")
    budget = parser.add_mutually_exclusive_group(required=True)
    budget.add_argument("--steps", type=int, help="optimizer steps (reproducible for a seed)")
    budget.add_argument("--minutes", type=float, help="wall-clock training budget instead of --steps")
    add_training_options(parser, batch_size=16)
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s")
    import torch

    torch.set_num_threads(args.threads)
    meta = train(args.split, args.out, args.minutes, args.val_clips, args.batch_size, args.lr, args.seed, args.cache,
                 args.steps)
    print(json.dumps(meta["val"]))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
