"""Train ``PoseNet`` on a sim split's robot renders with their ground-truth grip-site pose and opening.

    $ OMP_NUM_THREADS=1 python -m h2r_bench.policy.train --split sim-h2r/train --minutes 28 \\
          --out h2r_bench/policy/weights/posenet-sim-h2r.safetensors

The last ``--val-clips`` clips of the split are held out and scored after every epoch (position error
in cm, yaw error modulo a half turn in degrees, opening error in mm); training stops after
``--minutes`` of wall time with a cosine learning-rate schedule over that budget. The weights, the
config, the target normalization, the split's manifest hash, the camera rig and the held-out scores
go into one safetensors file (written atomically).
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


def _yaw_of_grip(quat: np.ndarray) -> np.ndarray:
    """Yaw (rad) of grip-site orientations (T, 4 wxyz), the gripper pointing down: R = rot_z(yaw) @ DOWN."""
    from h2r_bench.envs.geometry import mat_from_quat
    from h2r_bench.envs.robot import DOWN

    out = np.empty(len(quat))
    for i, q in enumerate(quat):
        r = mat_from_quat(q) @ DOWN.T
        out[i] = math.atan2(r[1, 0], r[0, 0])
    return out


def targets_of(eef_pose: np.ndarray, gripper: np.ndarray) -> np.ndarray:
    """(T, 6): position (3), cos 2 yaw, sin 2 yaw, opening."""
    yaw = _yaw_of_grip(eef_pose[:, 3:7])
    return np.concatenate([eef_pose[:, :3], np.cos(2 * yaw)[:, None], np.sin(2 * yaw)[:, None], gripper[:, None]], 1).astype(np.float32)


def load_split(root: Path, config, clip_ids: list[str] | None = None):
    """Frames (N, 3, h, w) uint8 at the net's size, targets (N, 6), clip index per frame."""
    import torch
    from tqdm import tqdm

    from h2r_bench.dataset.layout import load_extras
    from h2r_bench.dataset.loader import PairedClipDataset
    from h2r_bench.policy.net import prepare

    ds = PairedClipDataset(root)
    ids = clip_ids or ds.clip_ids
    frames, targets, owner = [], [], []
    for i, cid in enumerate(tqdm(ids, desc=f"decoding {root.name}", unit="clip")):
        extras = load_extras(root, cid, keys=("eef_pose", "gripper"))
        if "eef_pose" not in extras or "gripper" not in extras:
            from h2r_bench.errors import DatasetError

            raise DatasetError(f"{root}: clip {cid} has no eef_pose/gripper extras; PoseNet trains on sim splits")
        video = ds.video(cid)
        frames.append((prepare(video, config) * 255).round().to(torch.uint8))
        targets.append(torch.from_numpy(targets_of(extras["eef_pose"], extras["gripper"])))
        owner.append(torch.full((len(video),), i))
    ds.close()
    return torch.cat(frames), torch.cat(targets), torch.cat(owner)


def _augment(x, gen):
    import torch

    b = len(x)
    gain = 1 + 0.2 * (torch.rand(b, 1, 1, 1, generator=gen) - 0.5) * 2
    chan = 1 + 0.05 * (torch.rand(b, 3, 1, 1, generator=gen) - 0.5) * 2
    bias = 0.05 * (torch.rand(b, 1, 1, 1, generator=gen) - 0.5) * 2
    noise = 0.02 * torch.randn(x.shape, generator=gen)
    return (x * gain * chan + bias + noise).clamp(0, 1)


def scores(pred: np.ndarray, target: np.ndarray) -> dict[str, float]:
    """Held-out errors of de-normalized outputs (N, 6)."""
    pos = np.linalg.norm(pred[:, :3] - target[:, :3], axis=1) * 100
    yaw_p = np.arctan2(pred[:, 4], pred[:, 3]) / 2
    yaw_t = np.arctan2(target[:, 4], target[:, 3]) / 2
    dyaw = np.degrees(np.abs((yaw_p - yaw_t + np.pi / 2) % np.pi - np.pi / 2))
    opening = np.abs(pred[:, 5] - target[:, 5]) * 1000
    return {"pos_cm_mean": float(pos.mean()), "pos_cm_p90": float(np.percentile(pos, 90)),
            "yaw_deg_mean": float(dyaw.mean()), "opening_mm_mean": float(opening.mean())}


def _cached(local, config, clip_ids: list[str], cache: Path | None):
    """Decoded frames and targets of ``clip_ids``, kept as .npy in ``cache`` (keyed by manifest, ids, size)."""
    import hashlib

    import torch

    if cache is None:
        return load_split(local.root, config, clip_ids)[:2]
    key = hashlib.sha256(f"{local.manifest_hash}:{config.height}x{config.width}:{','.join(clip_ids)}".encode()).hexdigest()[:16]
    xf, yf = Path(cache) / f"posenet-{key}-x.npy", Path(cache) / f"posenet-{key}-y.npy"
    if xf.is_file() and yf.is_file():
        return torch.from_numpy(np.load(xf)), torch.from_numpy(np.load(yf))
    x, y, _ = load_split(local.root, config, clip_ids)
    Path(cache).mkdir(parents=True, exist_ok=True)
    np.save(xf, x.numpy())
    np.save(yf, y.numpy())
    return x, y


def train(split: str, out: Path, minutes: float, val_clips: int, batch_size: int, lr: float, seed: int,
          cache: Path | None = None) -> dict:
    import torch

    from h2r_bench.envs.splits import get_split
    from h2r_bench.policy.estimator import save_weights
    from h2r_bench.policy.net import PoseNet, PoseNetConfig
    from h2r_bench.splits import resolve_split

    torch.manual_seed(seed)
    local = resolve_split(split)
    camera = get_split(local.name).camera
    config = PoseNetConfig()
    ids = local.clip_ids
    train_ids, val_ids = ids[: len(ids) - val_clips], ids[len(ids) - val_clips :]
    x_tr, y_tr = _cached(local, config, train_ids, cache)
    x_va, y_va = _cached(local, config, val_ids, cache)
    mean, std = y_tr.mean(0), y_tr.std(0).clamp_min(1e-4)
    net = PoseNet(config)
    opt = torch.optim.AdamW(net.parameters(), lr=lr, weight_decay=1e-4)
    gen = torch.Generator().manual_seed(seed)
    budget, start, step, epoch, history = minutes * 60, time.time(), 0, 0, []
    weight = torch.tensor([4.0, 4.0, 4.0, 1.0, 1.0, 2.0])  # position first: it decides the grasp

    def evaluate() -> dict[str, float]:
        net.eval()
        with torch.no_grad():
            pred = torch.cat([net(x_va[i : i + 64].float() / 255) for i in range(0, len(x_va), 64)]) * std + mean
        net.train()
        return scores(pred.numpy(), y_va.numpy())

    done = False
    while not done:
        epoch += 1
        order = torch.randperm(len(x_tr), generator=gen)
        for i in range(0, len(order) - batch_size + 1, batch_size):
            elapsed = time.time() - start
            if elapsed >= budget:
                done = True
                break
            for group in opt.param_groups:
                group["lr"] = lr * 0.5 * (1 + math.cos(math.pi * elapsed / budget))
            idx = order[i : i + batch_size]
            x = _augment(x_tr[idx].float() / 255, gen)
            loss = (((net(x) - (y_tr[idx] - mean) / std) ** 2) * weight).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
            step += 1
            if step % 50 == 0:
                log.info("epoch %d step %d %.0fs loss %.4f", epoch, step, elapsed, loss.item())
        val = evaluate()
        history.append({"epoch": epoch, "step": step, "seconds": round(time.time() - start), **val})
        log.info("epoch %d held-out %s", epoch, json.dumps(val))
    meta = {"split": local.name, "manifest_hash": local.manifest_hash, "camera": camera, "train_clips": len(train_ids),
            "val_clips": len(val_ids), "steps": step, "epochs": epoch, "minutes": minutes, "batch_size": batch_size,
            "lr": lr, "seed": seed, "val": history[-1] if history else {}, "history": history,
            "command": f"OMP_NUM_THREADS=1 python -m h2r_bench.policy.train --split {split} --minutes {minutes} "
                       f"--val-clips {val_clips} --batch-size {batch_size} --lr {lr} --seed {seed} --out {out}"}
    save_weights(out, net, mean.numpy(), std.numpy(), meta)
    return meta


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m h2r_bench.policy.train", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--split", default="sim-h2r/train", help="sim split with eef_pose/gripper extras")
    parser.add_argument("--out", type=Path, required=True, help="safetensors file to write")
    parser.add_argument("--minutes", type=float, default=28.0, help="wall-clock training budget (default 28)")
    parser.add_argument("--val-clips", type=int, default=20, help="last N clips held out (default 20)")
    parser.add_argument("--batch-size", type=int, default=32)
    parser.add_argument("--lr", type=float, default=1e-3)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--cache", type=Path, help="folder to keep the decoded frames in between runs")
    parser.add_argument("--threads", type=int, default=int(os.environ.get("OMP_NUM_THREADS", "1")))
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s")
    import torch

    torch.set_num_threads(args.threads)
    meta = train(args.split, args.out, args.minutes, args.val_clips, args.batch_size, args.lr, args.seed, args.cache)
    print(json.dumps(meta["val"]))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
