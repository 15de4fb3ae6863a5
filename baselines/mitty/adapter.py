"""The ``mitty`` model adapter: Mitty (Wan 2.2 in-context video diffusion) behind `VideoModel`.

With no ``weights`` option it loads the tiny checkpoint shipped in ``h2r_bench/baselines/mitty/weights``
(a few-million-parameter Wan-architecture transformer trained on sim-h2r/train on a CPU; see
``configs/tiny.json``), and says so in metrics.json. ``weights=DIR`` takes a trainer output folder, a
Mitty weights folder (tiny, or ``kind: wan`` = LoRA + extras on a Wan 2.2 base) or a bare diffusers Wan 2.2
directory (untrained Mitty). ``h2r`` conditions on the human video and the text; ``hi2r`` also on the
first robot frame as clean tokens at t = 0.
"""

from __future__ import annotations

from typing import Any

import torch

from h2r_bench.errors import ModelError
from h2r_bench.models.base import ModelInput, VideoModel
from h2r_bench.models.options import Option

DTYPES = {"float32": torch.float32, "bfloat16": torch.bfloat16, "float16": torch.float16}


class Mitty(VideoModel):
    name = "mitty"
    description = ("Mitty: Wan 2.2 in-context video diffusion (diffusers + peft); default: the shipped tiny "
                   "sim-trained checkpoint, `--model-arg weights=DIR` for real or trained weights")
    options = {
        "weights": Option("trainer output / Mitty weights dir / diffusers Wan 2.2 dir (default: the shipped tiny "
                          "checkpoint)"),
        "base": Option("diffusers Wan 2.2 directory for a LoRA weights dir (overrides its mitty.json 'base')"),
        "steps": Option("UniPC sampling steps (default: the checkpoint's sample_steps, 4 for the shipped tiny one; the "
                        "paper uses 50)", int,
                        minimum=1, from_record=True),
        "guidance": Option("classifier-free guidance on the text (default: the checkpoint's, 1 = off for the tiny one; "
                           "the paper uses 5)", float, minimum=0, from_record=True),
        "shift": Option("the sampler's flow shift (default: the checkpoint's flow_shift, 5)", float, minimum=0, from_record=True),
        "attention": Option("self-attention mask: mitty (conditions see only themselves) or full (bidirectional)",
                            choices=("mitty", "full"), from_record=True),
        "use_human": Option("false = the paper's 'w/o human video' ablation (only meaningful with weights trained so)",
                            bool, from_record=True),
        "use_text": Option("false = the paper's 'w/o text' ablation", bool, from_record=True),
        "dtype": Option("default float32 on CPU, bfloat16 on CUDA", choices=tuple(DTYPES), from_record=True),
    }

    def __init__(self, device: str = "cpu", **config: Any):
        super().__init__(device=device, **config)
        config = self.config  # parsed and checked against `options`
        from h2r_bench.baselines.mitty.config import MittyConfigError
        from h2r_bench.baselines.mitty.pipeline import MittyPipeline
        from h2r_bench.baselines.mitty.weights import SHIPPED, load_components, parameter_count

        default_dtype = "bfloat16" if str(device).startswith("cuda") else "float32"
        dtype_name = config.get("dtype", default_dtype)
        self.shipped = "weights" not in config
        folder = SHIPPED if self.shipped else config["weights"]
        try:
            comps = load_components(folder, base=config.get("base"), dtype=DTYPES[dtype_name])
        except MittyConfigError as err:
            if self.shipped:
                raise ModelError(f"model mitty: the shipped tiny checkpoint is missing or broken ({err}); "
                                 "reinstall h2r-bench or pass --model-arg weights=DIR") from err
            raise
        cfg = comps.config
        if "attention" in config:
            cfg.variant = comps.transformer.variant = config["attention"]
        for key in ("use_human", "use_text"):
            if key in config:
                setattr(cfg, key, config[key])
        self.steps = int(config.get("steps", cfg.sample_steps))
        self.guidance = float(config.get("guidance", cfg.guidance))
        if "shift" in config:
            cfg.flow_shift = float(config["shift"])
        if cfg.kind == "tiny" and DTYPES[dtype_name] != torch.float32:
            comps.transformer.to(DTYPES[dtype_name])
            comps.text_encoder.to(DTYPES[dtype_name])
        self.components = comps
        self.pipeline = MittyPipeline(comps, device=device)
        self.parameters = parameter_count(comps)

    def generate(self, inputs: ModelInput) -> torch.Tensor:
        first = inputs.first_robot_frame if inputs.mode == "hi2r" else None
        if inputs.mode == "hi2r" and first is None:
            raise ModelError("model mitty: hi2r mode needs the first robot frame")
        return self.pipeline(inputs.human, inputs.task, inputs.seeds, first_frame=first, steps=self.steps,
                             guidance=self.guidance)

    def info(self) -> dict[str, Any]:
        from h2r_bench.baselines.mitty.weights import SHIPPED_NAME

        cfg = self.components.config
        training = dict(cfg.training)
        training.pop("train_config", None)
        if cfg.kind == "tiny":
            what = (f"tiny Mitty ({self.parameters['transformer'] / 1e6:.2f}M-parameter Wan 2.2-architecture transformer, "
                    f"linear patch-PCA codec, hashed-word text embedding), trained from scratch on "
                    f"{training.get('split', '?')} for {training.get('steps', '?')} steps on CPU: "
                    "a simulation-trained stand-in, not the paper's TI2V-5B model")
        else:
            what = f"Mitty on Wan 2.2 ({cfg.base}), LoRA r={(cfg.lora or {}).get('r')}"
        # `weights` is the one-line statement the schema and the board read; `checkpoint` holds the details.
        size = f"{self.parameters['transformer'] / 1e6:.2f}M" + (" (tiny, sim-trained)" if cfg.kind == "tiny" else "")
        return {**super().info(), "weights": f"{what} ({'shipped' if self.shipped else self.components.source})",
                "params": size,
                "checkpoint": {
            "source": "shipped tiny checkpoint" if self.shipped else str(self.components.source),
            "path": SHIPPED_NAME if self.shipped else str(self.components.source), "kind": cfg.kind, "what": what, "parameters": self.parameters,
            "training": training, "attention": cfg.variant, "use_human": cfg.use_human, "use_text": cfg.use_text,
            "sampler": {"scheduler": "UniPCMultistepScheduler (flow_prediction)", "flow_shift": cfg.flow_shift,
                        "steps": self.steps, "guidance": self.guidance}}}
