"""Mitty's two configurations, read from and written to JSON.

``ModelConfig`` is what a weights directory's ``mitty.json`` holds: which model (the ``tiny`` default or a
``wan`` base directory plus LoRA), the attention variant, the ablations, the flow-matching schedule and
the sampler defaults; for the tiny model also the constructor arguments of its transformer, codec and text
encoder (each of which also writes its own diffusers ``config.json``). ``TrainConfig`` is the trainer's
part of a training config file (``{"model": {...}, "train": {...}}``; see ``configs/``).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

from h2r_bench.errors import H2RError

FORMAT = "h2r-bench-mitty/1"
CONFIG_FILE = "mitty.json"


class MittyConfigError(H2RError):
    """A Mitty config file or weights directory is missing, malformed or inconsistent."""


def default_lora() -> dict[str, Any]:
    """The released Mitty LoRA: r = alpha = 96 on the four attention projections (self- and cross-attention)."""
    return {"r": 96, "alpha": 96, "target_modules": ["to_q", "to_k", "to_v", "to_out.0"], "dropout": 0.0}


@dataclass
class ModelConfig:
    kind: str = "tiny"  # "tiny" (everything in the weights dir) or "wan" (a diffusers Wan 2.2 dir + LoRA)
    base: str | None = None  # kind "wan": the diffusers-format Wan2.2-TI2V-5B directory
    variant: str = "mitty"  # self-attention mask: "mitty" (released code) or "full" (the paper's equations)
    use_human: bool = True  # False: the paper's "w/o human video" ablation
    use_text: bool = True  # False: the paper's "w/o text" ablation
    # True: diffuse the robot latents' difference from the human latents (robot = human + r) instead of the robot
    # latents themselves; a tiny-model choice (not the released Mitty's), and with a linear codec the decoded
    # difference is added to the human pixels. False (default, the released formulation) for the real model.
    residual: bool = False
    # A number: precondition the output as EDM does (Karras et al. 2022), v = F + c_skip(sigma) x_t, with c_skip the
    # best linear predictor of the flow noise - x0 from x_t for data of this standard deviation; the network learns
    # only what that misses. A tiny-model choice: its 128-wide tokens cannot carry a 192-value latent patch through,
    # so without the skip it cannot even pass the noise on. None (the released formulation) for the real model.
    sigma_data: float | None = None
    flow_shift: float = 5.0
    num_train_timesteps: int = 1000
    sample_steps: int = 50
    guidance: float = 5.0
    lora: dict[str, Any] | None = None  # kind "wan": {"r", "alpha", "target_modules", "dropout"}; None = no LoRA
    transformer: dict[str, Any] = field(default_factory=dict)  # kind "tiny": WanTransformer3DModel kwargs
    text_encoder: dict[str, Any] = field(default_factory=dict)  # kind "tiny": HashTextEncoder kwargs
    codec: dict[str, Any] = field(default_factory=dict)  # kind "tiny": PatchPCACodec kwargs
    training: dict[str, Any] = field(default_factory=dict)  # written by the trainer: split, steps, seconds

    def __post_init__(self):
        if self.kind not in ("tiny", "wan"):
            raise MittyConfigError(f"model.kind must be 'tiny' or 'wan', got {self.kind!r}")
        if self.variant not in ("mitty", "full"):
            raise MittyConfigError(f"model.variant must be 'mitty' or 'full', got {self.variant!r}")
        if self.residual and self.kind != "tiny":
            raise MittyConfigError("model.residual is a tiny-model option (it needs the linear patch codec)")
        if self.sigma_data is not None and (self.kind != "tiny" or not self.sigma_data > 0):
            raise MittyConfigError(f"model.sigma_data is a positive tiny-model option, got {self.sigma_data!r} for kind {self.kind!r}")

    @classmethod
    def from_dict(cls, data: dict[str, Any], where: str = "config") -> ModelConfig:
        data = {k: v for k, v in data.items() if k != "format"}
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise MittyConfigError(f"{where}: unknown model keys {unknown}; known: {sorted(known)}")
        return cls(**data)

    def to_dict(self) -> dict[str, Any]:
        return {"format": FORMAT, **asdict(self)}


@dataclass
class TrainConfig:
    seed: int = 0
    batch_size: int = 2
    grad_accum: int = 1
    lr: float = 1e-4  # scaled by sqrt(grad_accum x processes), as the released trainer does
    betas: tuple[float, float] = (0.9, 0.95)
    weight_decay: float = 1e-2
    warmup_steps: int = 0
    decay_steps: int = 0  # the learning rate falls linearly to 0 over the last decay_steps of max_steps
    max_steps: int = 20000
    time_budget_s: float | None = None  # stop (and save) after this many seconds of training
    save_every_steps: int = 500
    save_every_s: float | None = None  # also save when this many seconds passed since the last save
    keep_checkpoints: int = 2
    text_drop: float = 0.1
    hi2r_prob: float = 0.5  # per step: train hi2r (first frame as condition) with this probability, else h2r
    crop: list[int] | None = None  # train on random (h, w) latent crops (RoPE is relative), full grid at inference
    crop_prob: float = 1.0  # probability of cropping a step (the rest see the full grid)
    codec_fit_clips: int = 48
    holdout: int = 0  # the first N clips of each split are not trained on (choose sampler settings on them)
    gradient_checkpointing: bool = False
    mixed_precision: str = "no"  # accelerate's: "no" on CPU, "bf16" on GPUs
    log_every: int = 10

    @classmethod
    def from_dict(cls, data: dict[str, Any], where: str = "config") -> TrainConfig:
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise MittyConfigError(f"{where}: unknown train keys {unknown}; known: {sorted(known)}")
        cfg = cls(**data)
        cfg.betas = tuple(cfg.betas)
        return cfg


MAX_CONFIG_BYTES = 2**20  # a config is a few hundred bytes


def read_config_json(path: Path, what: str) -> Any:
    """A user's JSON config file, bounded in size and depth (``h2r_bench.safejson``); ``MittyConfigError`` naming
    ``what`` otherwise."""
    from h2r_bench import safejson

    try:
        return safejson.loads(safejson.read_capped(path, MAX_CONFIG_BYTES))
    except safejson.JSONProblems as err:
        raise MittyConfigError(f"{what}: {err.problems[0].removeprefix('(file): ')}") from None
    except OSError as err:
        raise MittyConfigError(f"{what}: cannot read it ({err.strerror})") from None


def load_train_file(path: str | Path) -> tuple[ModelConfig, TrainConfig]:
    path = Path(path)
    if not path.is_file():
        raise MittyConfigError(f"--config {path}: no such file (examples: h2r_bench/baselines/mitty/configs/*.json)")
    data = read_config_json(path, f"--config {path}")
    if not isinstance(data, dict) or set(data) - {"model", "train", "comment"}:
        raise MittyConfigError(f"--config {path}: expected an object with keys 'model' and 'train'")
    return (ModelConfig.from_dict(data.get("model", {}), str(path)),
            TrainConfig.from_dict(data.get("train", {}), str(path)))
