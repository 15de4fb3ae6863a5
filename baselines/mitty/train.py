"""Mitty's trainer: flow matching on the in-context sequence, on accelerate.

One step: a batch of cached clip latents; per step the mode is drawn (``hi2r`` with probability
``hi2r_prob``, else ``h2r``) so one checkpoint serves both; text dropped per sample with probability
``text_drop``; sigma = shift u / (1 + (shift - 1) u), u ~ U(0, 1); x_t = (1 - sigma) x0 + sigma noise;
loss = MSE(v, noise - x0) on the robot tokens; in ``hi2r`` the first latent frame of x_t is the clean x0
(Wan 2.2 TI2V's image conditioning, see ``transformer``) and is left out of the loss; the learning rate warms up, stays, then decays linearly (`lr_factor`). This is the released code's flow matching, not the
DDPM epsilon objective the paper writes. AdamW (0.9, 0.95), lr scaled by sqrt(grad_accum x processes),
weight decay 1e-2. The tiny model trains everything; the real one only its LoRA and the condition
patch embedding. All randomness comes from one seeded generator whose state is checkpointed, so a run
is deterministic for a seed and a resumed run continues the same sequence.

The split is encoded once (the codec is fitted first for the tiny model) and cached in
``OUT/cache/``; checkpoints go to ``OUT/checkpoints/step-N/`` (weights as in ``weights.py`` plus
``optimizer.pt``, read back with ``weights_only=True``), losses to ``OUT/loss.jsonl`` and ``OUT/loss.png``.
"""

from __future__ import annotations

import hashlib
import json
import logging
import math
import shutil
import time
from dataclasses import asdict
from pathlib import Path

import torch

from h2r_bench.atomic import write_json_atomic
from h2r_bench.baselines.mitty.config import ModelConfig, MittyConfigError, TrainConfig, load_train_file
from h2r_bench.baselines.mitty.weights import (CHECKPOINTS, MittyComponents, build_tiny, build_wan, latest_checkpoint,
                                               load_components, parameter_count, save_components)

log = logging.getLogger(__name__)
OPTIMIZER_FILE = "optimizer.pt"
STATE_FILE = "trainer_state.json"
LOSS_FILE = "loss.jsonl"


class TrainModule(torch.nn.Module):
    """Transformer + text encoder in one module (what accelerate prepares), returning the loss."""

    def __init__(self, comps: MittyComponents):
        super().__init__()
        self.transformer = comps.transformer
        self.text_encoder = comps.text_encoder
        self.config = comps.config

    def forward(self, x0, human, hi2r, text_ids, noise, sigma):
        text = self.text_encoder(text_ids)
        dtype = self.transformer.dtype
        xt = (1 - sigma.view(-1, 1, 1, 1, 1)) * x0 + sigma.view(-1, 1, 1, 1, 1) * noise
        fixed = bool(hi2r)
        if fixed:  # TI2V: the first latent frame is the given (clean) first robot frame
            xt = torch.cat([x0[:, :, :1], xt[:, :, 1:]], dim=2)
        cast = lambda x: None if x is None else x.to(dtype)  # noqa: E731
        pred = self.transformer(cast(xt), sigma * self.config.num_train_timesteps, cast(text), cast(human),
                                first_frame_fixed=fixed)
        start = 1 if fixed else 0
        return torch.nn.functional.mse_loss(pred[:, :, start:].float(), (noise - x0)[:, :, start:].float())


def trainable_parameters(comps: MittyComponents) -> list[torch.nn.Parameter]:
    if comps.config.kind == "tiny":
        params = list(comps.transformer.parameters()) + list(comps.text_encoder.parameters())
    else:
        for p in comps.transformer.parameters():
            p.requires_grad_(False)
        for p in comps.text_encoder.parameters():
            p.requires_grad_(False)
        for name, p in comps.transformer.named_parameters():
            if "lora_" in name or name.startswith("cond_patch_embedding."):
                p.requires_grad_(True)
        params = [p for p in comps.transformer.parameters() if p.requires_grad]
    return params


def lr_factor(step: int, cfg: TrainConfig) -> float:
    """Linear warmup over ``warmup_steps``, constant, then linear decay to 0 over the last ``decay_steps``."""
    warm = min(1.0, (step + 1) / max(1, cfg.warmup_steps))
    if cfg.decay_steps <= 0:
        return warm
    return min(warm, max(0.0, (cfg.max_steps - step) / cfg.decay_steps))


# -- data: encode the split once ---------------------------------------------------------------------------
def _clips(root, ids):
    from h2r_bench.dataset.loader import PairedClipDataset

    dataset = PairedClipDataset(root)
    for clip_id in ids:
        yield dataset.clip(clip_id)


def _codec_digest(codec) -> str:
    h = hashlib.sha256()
    for name, t in sorted(codec.state_dict().items()):
        h.update(name.encode())
        h.update(t.detach().cpu().float().numpy().tobytes())
    return h.hexdigest()[:16]


def encode_split(comps: MittyComponents, split, cache_dir: Path, progress: bool = True) -> dict[str, torch.Tensor]:
    """Latents of every clip of ``split`` (human, robot; float16) and text token ids, cached by manifest + codec."""
    from safetensors.torch import load_file, save_file
    from tqdm.auto import tqdm

    key = f"{split.manifest_hash.removeprefix('sha256:')[:16]}-{_codec_digest(comps.codec)}"
    path = cache_dir / f"latents-{key}.safetensors"
    if path.is_file():
        return load_file(path)
    human, robot, texts = [], [], []
    for clip in tqdm(_clips(split.root, split.clip_ids), total=len(split.clip_ids), desc="encoding split", disable=not progress):
        pair = torch.from_numpy(__import__("numpy").stack([clip.human, clip.robot]))
        lat = comps.codec.encode(pair).cpu().to(torch.float16)
        human.append(lat[0])
        robot.append(lat[1])
        texts.append(clip.task)
    ids = comps.text_encoder.tokenize(texts)
    data = {"human": torch.stack(human), "robot": torch.stack(robot), "text_ids": ids,
            "empty_ids": comps.text_encoder.tokenize([""])}
    cache_dir.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    save_file({k: v.contiguous() for k, v in data.items()}, str(tmp))
    tmp.replace(path)
    return data


def training_ids(split, holdout: int) -> list[str]:
    """The clips a run trains on: all but the first ``holdout`` of the split (held out to choose sampler settings)."""
    return split.clip_ids[holdout:]


def fit_codec(comps: MittyComponents, splits: list, num_clips: int, seed: int, holdout: int = 0,
              progress: bool = True) -> None:
    """Fit the patch codec on ``num_clips`` training clips, taken in turn from each split."""
    from tqdm.auto import tqdm

    per = -(-num_clips // len(splits))
    chosen = [(split, cid) for split in splits for cid in training_ids(split, holdout)[:per]][: max(num_clips, len(splits))]

    def videos():
        for split, cid in tqdm(chosen, desc="fitting codec", disable=not progress):
            clip = next(_clips(split.root, [cid]))
            yield clip.human
            yield clip.robot

    comps.codec.fit(videos(), seed=seed)
    names = " + ".join(f"{s.name} (manifest {s.manifest_hash[:19]})" for s in splits)
    comps.codec.register_to_config(fitted_on=f"{names}: {len(chosen)} clips")


# -- the loop ------------------------------------------------------------------------------------------------
def _sample_batch(data, cfg: TrainConfig, model_cfg: ModelConfig, gen: torch.Generator, batch_size: int, shard):
    idx = shard[torch.randint(len(shard), (batch_size,), generator=gen)]
    robot = data["robot"][idx].float()
    human = data["human"][idx].float()
    ids = data["text_ids"][idx].clone()
    hi2r = torch.rand((), generator=gen).item() < cfg.hi2r_prob
    crop = cfg.crop is not None and torch.rand((), generator=gen).item() < cfg.crop_prob
    if crop:
        ch, cw = cfg.crop
        _, _, _, hh, ww = robot.shape
        oy = int(torch.randint(0, hh - ch + 1, (), generator=gen))
        ox = int(torch.randint(0, ww - cw + 1, (), generator=gen))
        robot, human = robot[..., oy:oy + ch, ox:ox + cw], human[..., oy:oy + ch, ox:ox + cw]
    drop = torch.rand(batch_size, generator=gen) < cfg.text_drop
    if not model_cfg.use_text:
        drop[:] = True
    ids[drop] = data["empty_ids"][0]
    # residual: diffuse robot - human (in hi2r its first latent frame is then known: robot0 - human0)
    x0 = robot - human if model_cfg.residual else robot
    noise = torch.randn(x0.shape, generator=gen)
    u = torch.rand(batch_size, generator=gen)
    shift = model_cfg.flow_shift
    sigma = shift * u / (1 + (shift - 1) * u)
    return dict(x0=x0, human=human if model_cfg.use_human else None, hi2r=torch.tensor(hi2r), text_ids=ids, noise=noise,
                sigma=sigma), hi2r


def plot_losses(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not rows:
        return
    steps = [r["step"] for r in rows]
    loss = torch.tensor([r["loss"] for r in rows])
    k = max(1, len(rows) // 50)
    smooth = torch.nn.functional.avg_pool1d(loss.view(1, 1, -1), k, stride=1).view(-1) if len(rows) >= k else loss
    fig, ax = plt.subplots(figsize=(7, 3.5), dpi=100)
    ax.plot(steps, loss.tolist(), lw=0.5, alpha=0.4, label="logged loss")
    ax.plot(steps[k - 1:], smooth.tolist(), lw=1.5, label=f"mean of {k}")
    ax.set_xlabel("step")
    ax.set_ylabel("flow-matching MSE")
    ax.set_yscale("log")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    tmp = path.with_name(f".{path.stem}.tmp.png")
    fig.savefig(tmp)
    plt.close(fig)
    tmp.replace(path)


def _read_losses(out: Path, upto: int) -> list[dict]:
    path = out / LOSS_FILE
    if not path.is_file():
        return []
    rows = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    return [r for r in rows if r["step"] <= upto]


SCHEDULE = ("max_steps", "decay_steps", "time_budget_s", "save_every_steps", "save_every_s")  # may change on resume


def _check_resume(previous: Path, model_cfg: ModelConfig, cfg: TrainConfig, splits: list) -> list[dict]:
    """A resumed run continues the same run: same splits (by manifest), same model and training settings; only the
    schedule's length (``SCHEDULE``) may change, and each change is returned for the training record."""
    recorded = load_components(previous).config
    training = recorded.training
    was = training.get("splits") or [{"name": training.get("split"), "manifest_hash": training.get("manifest_hash")}]
    now = [{"name": s.name, "manifest_hash": s.manifest_hash} for s in splits]
    if [(w.get("name"), w.get("manifest_hash")) for w in was] != [(n["name"], n["manifest_hash"]) for n in now]:
        raise MittyConfigError(f"--resume: {previous} was trained on {', '.join(str(w.get('name')) for w in was)}, not on "
                               f"{', '.join(n['name'] for n in now)} (or the split's data changed); use another --out")
    saved = {k: v for k, v in (training.get("train_config") or {}).items()}
    wanted = {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(cfg).items()}
    differs = sorted(k for k in wanted if k in saved and saved[k] != wanted[k] and k not in SCHEDULE)
    if differs:
        shown = ", ".join(f"{k}: {saved[k]!r} -> {wanted[k]!r}" for k in differs)
        raise MittyConfigError(f"--resume: the config differs from the run in {previous.parent.parent} ({shown}); "
                               "resume with the config it started with, or use another --out")
    changes = list(training.get("schedule_changes") or [])
    moved = {k: [saved[k], wanted[k]] for k in SCHEDULE if k in saved and saved[k] != wanted[k]}
    if moved:
        changes.append({"at_step": training.get("steps"), **moved})
    return changes


def train(split: str | list[str], config_file: str | Path, out: str | Path, max_steps: int | None = None,
          resume: bool = False, holdout: int | None = None, progress: bool = True) -> Path:
    """Train Mitty on ``split`` (a name, a comma-separated list, or a list: one model on all of them); returns the
    last checkpoint folder. ``max_steps`` pauses the run there (``--resume`` continues it); the learning-rate
    schedule always follows the config's ``train.max_steps``, so a paused and resumed run equals an uninterrupted one."""
    from accelerate import Accelerator
    from tqdm.auto import tqdm

    from h2r_bench.splits import resolve_split

    model_cfg, cfg = load_train_file(config_file)
    if holdout is not None:
        cfg.holdout = int(holdout)
    stop_at = cfg.max_steps if max_steps is None else int(max_steps)
    if stop_at > cfg.max_steps:
        raise MittyConfigError(f"--max-steps {stop_at}: beyond the config's schedule (train.max_steps = {cfg.max_steps} in "
                               f"{config_file}); --max-steps only pauses a run, the schedule is the config's")
    out = Path(out)
    previous = latest_checkpoint(out) if out.is_dir() else None
    if previous is not None and not resume:
        raise MittyConfigError(f"--out {out}: holds checkpoints already ({previous.name}); pass --resume to continue, or another --out")
    if resume and previous is None and (out / CHECKPOINTS).is_dir():
        log.warning("--resume: no complete checkpoint in %s; starting from scratch", out)
    if model_cfg.kind == "wan" and not model_cfg.lora:
        raise MittyConfigError(f"--config {config_file}: a 'wan' model trains a LoRA; set model.lora (see configs/wan-ti2v-5b.json)")
    names = [n.strip() for n in split.split(",")] if isinstance(split, str) else list(split)
    splits = [resolve_split(n) for n in names]
    for s_ in splits:
        if len(s_.clip_ids) <= cfg.holdout:
            raise MittyConfigError(f"--split {s_.name}: {len(s_.clip_ids)} clips, not more than train.holdout = {cfg.holdout}")
    schedule_changes = _check_resume(previous, model_cfg, cfg, splits) if previous is not None else []
    accelerator = Accelerator(cpu=not torch.cuda.is_available(), gradient_accumulation_steps=cfg.grad_accum,
                              mixed_precision=cfg.mixed_precision)
    show = progress and accelerator.is_main_process
    if previous is not None:
        comps = load_components(previous)
        state = json.loads((previous / STATE_FILE).read_text())
    else:
        comps = build_tiny(model_cfg, cfg.seed) if model_cfg.kind == "tiny" else build_wan(model_cfg, model_cfg.base)
        state = {"step": 0, "elapsed_s": 0.0}
        if model_cfg.kind == "tiny":
            # every process fits the same codec from the same clips (deterministic), so no broadcast is needed
            fit_codec(comps, splits, cfg.codec_fit_clips, cfg.seed, cfg.holdout, show)
    comps.codec.to(accelerator.device)
    comps.text_encoder.to(accelerator.device)
    if accelerator.is_main_process:  # the main process encodes the splits; the others read its cache
        for s_ in splits:
            encode_split(comps, s_, out / "cache", show)
    accelerator.wait_for_everyone()
    parts = [encode_split(comps, s_, out / "cache", False) for s_ in splits]
    data = {k: torch.cat([part[k][cfg.holdout:] for part in parts]) for k in ("human", "robot", "text_ids")}
    data["empty_ids"] = parts[0]["empty_ids"]
    if cfg.gradient_checkpointing:
        comps.transformer.wan.enable_gradient_checkpointing()
    module = TrainModule(comps)
    params = trainable_parameters(comps)
    if comps.config.kind == "wan":  # LoRA + extras train in float32 under bf16 autocast, as diffusers' scripts do
        for p in params:
            p.data = p.data.float()
    lr = cfg.lr * math.sqrt(cfg.grad_accum * accelerator.num_processes)
    optimizer = torch.optim.AdamW(params, lr=lr, betas=cfg.betas, weight_decay=cfg.weight_decay)
    scheduler = torch.optim.lr_scheduler.LambdaLR(optimizer, lambda s: lr_factor(s, cfg))
    gen = torch.Generator().manual_seed(cfg.seed * 1000 + accelerator.process_index)
    if previous is not None:
        saved = torch.load(previous / OPTIMIZER_FILE, weights_only=True)
        optimizer.load_state_dict(saved["optimizer"])
        scheduler.load_state_dict(saved["scheduler"])
        gen.set_state(saved["generator"])
    module, optimizer = accelerator.prepare(module, optimizer)
    module.train()
    shard = torch.arange(accelerator.process_index, data["robot"].shape[0], accelerator.num_processes)
    step, elapsed = int(state["step"]), float(state["elapsed_s"])
    rows = _read_losses(out, step)
    n_params = parameter_count(comps)
    if accelerator.is_main_process:
        out.mkdir(parents=True, exist_ok=True)
        (out / LOSS_FILE).write_text("".join(json.dumps(r) + "\n" for r in rows))
        log.info("training %s Mitty on %s (%d clips, %d held out per split): %s params, lr %.2e, from step %d",
                 model_cfg.kind, " + ".join(names), data["robot"].shape[0], cfg.holdout, n_params, lr, step)

    def save(final: bool = False) -> Path:
        folder = out / CHECKPOINTS / f"step-{step:07d}"
        if accelerator.is_main_process:
            comps.config.training = {
                "split": " + ".join(s_.name for s_ in splits), "manifest_hash": splits[0].manifest_hash,
                "splits": [{"name": s_.name, "manifest_hash": s_.manifest_hash, "clips": len(s_.clip_ids),
                            "held_out": s_.clip_ids[: cfg.holdout]} for s_ in splits],
                "steps": step, "seconds": round(elapsed, 1), "train_config": asdict(cfg), "parameters": n_params,
                "seed": cfg.seed, "processes": accelerator.num_processes,
                **({"schedule_changes": schedule_changes} if schedule_changes else {})}
            folder.mkdir(parents=True, exist_ok=True)
            torch.save({"optimizer": optimizer.state_dict(), "scheduler": scheduler.state_dict(), "generator": gen.get_state(),
                        "step": step}, folder / OPTIMIZER_FILE)
            write_json_atomic(folder / STATE_FILE, {"step": step, "elapsed_s": elapsed})
            save_components(comps, folder)  # mitty.json last: the checkpoint is complete
            plot_losses(rows, out / "loss.png")
            ckpts = sorted(p for p in (out / CHECKPOINTS).glob("step-*") if p != folder)
            for old in ckpts[: max(0, len(ckpts) - (cfg.keep_checkpoints - 1))]:
                shutil.rmtree(old, ignore_errors=True)
        accelerator.wait_for_everyone()
        return folder

    last_save, last_folder = time.monotonic(), None
    bar = tqdm(total=stop_at, initial=step, desc="train mitty", disable=not show)
    with (out / LOSS_FILE).open("a") if accelerator.is_main_process else open("/dev/null", "a") as losses:
        while step < stop_at and (cfg.time_budget_s is None or elapsed < cfg.time_budget_s):
            t0 = time.monotonic()
            for _ in range(cfg.grad_accum):
                batch, hi2r = _sample_batch(data, cfg, comps.config, gen, cfg.batch_size, shard)
                batch = {k: (v.to(accelerator.device) if v is not None else None) for k, v in batch.items()}
                with accelerator.accumulate(module):
                    loss = module(**batch)
                    accelerator.backward(loss)
                    if accelerator.sync_gradients:
                        accelerator.clip_grad_norm_(params, 1.0)
                    optimizer.step()
                    if accelerator.sync_gradients:
                        scheduler.step()
                    optimizer.zero_grad()
            step += 1
            elapsed += time.monotonic() - t0
            bar.update(1)
            if step % cfg.log_every == 0 or step == 1:
                row = {"step": step, "loss": float(loss.detach()), "mode": "hi2r" if hi2r else "h2r",
                       "lr": scheduler.get_last_lr()[0], "elapsed_s": round(elapsed, 1)}
                rows.append(row)
                losses.write(json.dumps(row) + "\n")
                losses.flush()
                bar.set_postfix(loss=f"{row['loss']:.4f}")
            due = step % cfg.save_every_steps == 0 or (cfg.save_every_s and time.monotonic() - last_save >= cfg.save_every_s)
            if due and step < stop_at:
                last_folder, last_save = save(), time.monotonic()
    bar.close()
    if last_folder is None or not last_folder.name.endswith(f"{step:07d}"):
        last_folder = save(final=True)
    if accelerator.is_main_process:
        log.info("saved %s after %d steps (%.0f s)", last_folder, step, elapsed)
    return last_folder
