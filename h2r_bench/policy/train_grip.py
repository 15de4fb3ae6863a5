"""Train the ``GripNet`` opening head on a sim split, on top of a trained keypoint net; write both into one file.

    $ OMP_NUM_THREADS=1 python -m h2r_bench.policy.train_grip --split sim-h2r/train \\
          --keypoints runs/train/keypointnet-sim-h2r.safetensors --steps 4000 \\
          --out h2r_bench/policy/weights/estimator-sim-h2r.safetensors

Training crops are placed by each frame's recorded joint angles, jittered by about the kinematic fit's own
error (shift, turn, scale), and the target is the recorded finger opening. The last ``--val-clips`` clips
(the keypoint net's held-out ones) are read as the estimator reads them: keypoints, kinematic fit, then
the crop at the fitted gripper. They are scored after every epoch for the opening error (mm) and for how
often the gripper command (opening < ``CLOSE_BELOW``) agrees with the recorded one, beside the same two
figures for the fit's own opening. The output file is rewritten (atomically) after every epoch.

``--init W`` starts from the grip head of another weights file; with ``--steps 0`` it only scores that head on the
fits of ``--keypoints`` and writes the pair (how a grip head joins a retrained keypoint net, its record kept).
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import time
from pathlib import Path

import numpy as np

log = logging.getLogger(__name__)
JITTER = {"shift_px": 2.0, "angle_rad": 0.08, "scale": 0.05}  # the fit is off by 0.8 px, 4.6 deg (p90)


def load_full_frames(local, clip_ids: list[str], cache: Path | None) -> np.ndarray:
    """Full-size robot frames (N, H, W, 3) uint8 of ``clip_ids`` in order, kept as .npy in ``cache`` (memory-mapped)."""
    from tqdm import tqdm

    from h2r_bench.dataset.loader import PairedClipDataset
    from h2r_bench.policy.train import cached_array

    def decode() -> np.ndarray:
        ds = PairedClipDataset(local.root)
        try:
            return np.concatenate([ds.video(cid) for cid in tqdm(clip_ids, desc=f"decoding {local.name}", unit="clip")])
        finally:
            ds.close()

    return cached_array(cache, "full", f"{local.manifest_hash}:full:{','.join(clip_ids)}", decode, mmap=True)


def fitted_geometry(estimator, frames: np.ndarray, labels: dict[str, np.ndarray], n_clips: int):
    """Crop geometry at the estimator's fitted poses (as at inference) and the fit's own openings, clip by clip."""
    from tqdm import tqdm

    from h2r_bench.policy.grip import CropGeometry, crop_geometry
    from h2r_bench.policy.net import prepare

    parts, fit_opening = [], []
    for i in tqdm(range(n_clips), desc="fitting held-out clips", unit="clip"):
        sel = labels["clip"] == i
        fits = estimator.fit(prepare(frames[sel], estimator.net.config), labels["camera_poses"][sel])
        parts.append(crop_geometry(estimator.kinematics, np.stack([f.q for f in fits]), labels["camera_poses"][sel],
                                   estimator.grip.config))
        fit_opening.append([f.opening for f in fits])
    geometry = CropGeometry.concat(parts)
    return geometry, np.concatenate(fit_opening)


def opening_scores(opening: np.ndarray, truth: np.ndarray) -> dict[str, float]:
    from h2r_bench.policy.estimator import CLOSE_BELOW

    err = np.abs(opening - truth) * 1000
    return {"opening_mm_mean": float(err.mean()), "opening_mm_p90": float(np.percentile(err, 90)),
            "command_agreement": float(np.mean((opening < CLOSE_BELOW) == (truth < CLOSE_BELOW)))}


def train(split: str, keypoints: Path, out: Path, steps: int, val_clips: int, batch_size: int, lr: float, seed: int,
          cache: Path | None = None, init: Path | None = None) -> dict:
    import torch

    from h2r_bench.envs.splits import get_split
    from h2r_bench.errors import H2RError
    from h2r_bench.policy.estimator import load_estimator, save_weights
    from h2r_bench.policy.grip import RIG_CONFIGS, GripNet, crop, crop_geometry, read_openings
    from h2r_bench.policy.train import _augment, load_labels, split_fovy
    from h2r_bench.splits import resolve_split

    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    local = resolve_split(split)
    estimator = load_estimator(keypoints)
    camera = get_split(local.name).camera
    if estimator.camera != camera:
        raise H2RError(f"{keypoints}: its keypoint net was trained on {estimator.camera}-camera renders, "
                       f"{local.name} uses the {camera} camera; train one with `python -m h2r_bench.policy.train --split {split}`")
    if estimator.meta.get("manifest_hash") not in (None, local.manifest_hash):
        log.warning("%s was trained on another version of %s", keypoints, local.name)
    init_record = None
    if init is not None:
        donor = load_estimator(init)
        if donor.grip is None:
            raise H2RError(f"{init}: holds no grip head to start from (--init)")
        net, init_record = donor.grip, {"path": str(init), **{k: v for k, v in donor.meta["grip"].items() if k != "history"}}
    else:
        net = GripNet(RIG_CONFIGS[camera])  # the crop of this camera rig
    estimator.grip = net
    ids = local.clip_ids
    train_ids, val_ids = ids[: len(ids) - val_clips], ids[len(ids) - val_clips :]
    lab_tr, lab_va = load_labels(local.root, train_ids), load_labels(local.root, val_ids)
    x_tr, x_va = load_full_frames(local, train_ids, cache), load_full_frames(local, val_ids, cache)
    kin = estimator.kinematics
    kin.fovy = split_fovy(local)
    geo_tr = crop_geometry(kin, lab_tr["joint_positions"], lab_tr["camera_poses"], net.config)
    geo_va, fit_open = fitted_geometry(estimator, x_va, lab_va, len(val_ids))
    truth_va = lab_va["gripper"]
    truth_geo = crop_geometry(kin, lab_va["joint_positions"], lab_va["camera_poses"], net.config)
    offset = np.linalg.norm(geo_va.center - truth_geo.center, axis=1)
    turn = np.degrees(np.abs((geo_va.angle - truth_geo.angle + np.pi) % (2 * np.pi) - np.pi))
    fit_scores = opening_scores(fit_open, truth_va)
    log.info("held-out crops at the fitted pose: centre off by %.2f px (p90 %.2f), turned by %.2f deg (p90 %.2f); "
             "the fit's own opening: %s", offset.mean(), np.percentile(offset, 90), turn.mean(), np.percentile(turn, 90),
             json.dumps(fit_scores))
    target = torch.as_tensor(lab_tr["gripper"], dtype=torch.float32)
    opt = torch.optim.AdamW(net.parameters(), lr=lr, weight_decay=1e-4)
    gen = torch.Generator().manual_seed(seed)
    start, step, epoch, history = time.time(), 0, 0, []
    meta = dict(estimator.meta)

    def save(val: dict) -> None:
        meta["grip"] = {
            "config": net.config.to_dict(), "jitter": JITTER, "steps": step, "epochs": epoch, "batch_size": batch_size,
            "lr": lr, "seed": seed, "split": local.name, "manifest_hash": local.manifest_hash,
            "train_clips": len(train_ids), "val_clips": len(val_ids), "fit_opening_val": fit_scores, "val": val,
            "history": history, "keypoints_from": str(keypoints), "init": init_record,
            "command": f"OMP_NUM_THREADS=1 python -m h2r_bench.policy.train_grip --split {split} --keypoints {keypoints} "
                       + (f"--init {init} " if init else "")
                       + f"--steps {steps} --val-clips {val_clips} --batch-size {batch_size} --lr {lr} --seed {seed} --out {out}"}
        save_weights(out, {"keypoints": estimator.net, "grip": net}, meta)

    net.train()
    while step < steps:
        epoch += 1
        order = torch.randperm(len(target), generator=gen).numpy()
        for i in range(0, len(order) - batch_size + 1, batch_size):
            if step >= steps:
                break
            for group in opt.param_groups:
                group["lr"] = lr * 0.5 * (1 + math.cos(math.pi * step / steps))
            idx = np.sort(order[i : i + batch_size])
            frames = torch.from_numpy(np.ascontiguousarray(x_tr[idx])).permute(0, 3, 1, 2).float() / 255
            g = geo_tr[idx].jittered(rng, **JITTER)
            crops = _augment(crop(frames, g, net.config.size), gen)
            pred = net(crops, torch.as_tensor(g.view, dtype=torch.float32))
            loss = (pred - target[idx]).abs().mean() * 1000  # mm
            opt.zero_grad()
            loss.backward()
            opt.step()
            step += 1
            if step % 50 == 0:
                log.info("epoch %d step %d %.0fs loss %.2f mm", epoch, step, time.time() - start, loss.item())
        val = opening_scores(read_openings(net, x_va, geo_va), truth_va)
        net.train()
        history.append({"epoch": epoch, "step": step, "seconds": round(time.time() - start), **val})
        log.info("epoch %d held-out %s", epoch, json.dumps(val))
        save(val)
    if steps == 0:  # scoring an --init head on these fits only
        net.eval()
        save(opening_scores(read_openings(net, x_va, geo_va), truth_va))
    return meta


def main(argv: list[str] | None = None) -> int:
    from h2r_bench.policy.train import add_training_options

    parser = argparse.ArgumentParser(prog="python -m h2r_bench.policy.train_grip", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--split", default="sim-h2r/train", help="sim split with joint_positions/gripper extras")
    parser.add_argument("--keypoints", type=Path, required=True,
                        help="weights of a trained keypoint net (`python -m h2r_bench.policy.train`) to build on")
    parser.add_argument("--out", type=Path, required=True, help="safetensors file to write (keypoint net + grip head)")
    parser.add_argument("--steps", type=int, default=4000, help="optimizer steps (0 with --init: score and write only)")
    parser.add_argument("--init", type=Path, help="weights file whose grip head to start from")
    add_training_options(parser, batch_size=64)  # --cache holds about 2 GB of full-size frames here
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s")
    import torch

    torch.set_num_threads(args.threads)
    meta = train(args.split, args.keypoints, args.out, args.steps, args.val_clips, args.batch_size, args.lr, args.seed,
                 args.cache, args.init)
    print(json.dumps(meta["grip"]["val"]))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
