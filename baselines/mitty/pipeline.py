"""Sampling: human video (+ first robot frame) + task text -> robot video, with diffusers' UniPC.

Method order as in diffusers' pipelines: ``encode_prompt``, ``prepare_latents``, ``__call__``.
The scheduler is ``UniPCMultistepScheduler`` in flow mode (``prediction_type="flow_prediction"``,
``use_flow_sigmas=True``, ``flow_shift`` 5), as diffusers' Wan 2.2 pipelines configure it; the
transformer predicts the flow ``noise - x0``. Classifier-free guidance drops the text (the human video
and the first frame stay): ``v = v_uncond + g (v_text - v_uncond)``; ``guidance`` 1 skips the
unconditional pass. The noise of each clip comes from its own seeded generator, so a clip's video
depends only on its seed (for a given batch size and device).

``hi2r`` conditions on the first robot frame as Wan 2.2 TI2V does: its latent (the codec codes frame 0
alone, so it is exactly the first latent frame of a clip that starts with it) replaces the first latent
frame of the sample before every step and after the last, and its tokens run at timestep 0. The output's
frame 0 is therefore the codec's reconstruction of the given frame.
"""

from __future__ import annotations

import torch
from tqdm.auto import tqdm

from h2r_bench.baselines.mitty.weights import MittyComponents


def flow_scheduler(shift: float, num_train_timesteps: int = 1000):
    from diffusers import UniPCMultistepScheduler

    return UniPCMultistepScheduler(prediction_type="flow_prediction", use_flow_sigmas=True, flow_shift=shift,
                                   num_train_timesteps=num_train_timesteps)


class MittyPipeline:
    def __init__(self, components: MittyComponents, device: str | torch.device = "cpu"):
        self.components = components
        self.config = components.config
        self.device = torch.device(device)
        for module in (components.transformer, components.codec, components.text_encoder):
            module.to(self.device).eval()

    def encode_prompt(self, texts: list[str]) -> torch.Tensor:
        if not self.config.use_text:
            texts = [""] * len(texts)
        return self.components.text_encoder.encode(texts).to(self.device)

    def encode_conditions(self, human: torch.Tensor, first_frame: torch.Tensor | None):
        """Human latents (None in the w/o-human ablation) and, in hi2r, the target's fixed first latent frame
        (the first robot frame's latent, minus the human's first latent frame for a residual model)."""
        codec = self.components.codec
        human_lat = codec.encode(human.to(self.device))
        first_lat = None
        if first_frame is not None:
            first_lat = codec.encode(first_frame[:, None].to(self.device))
            if self.config.residual:
                first_lat = first_lat - human_lat[:, :, :1]
        return (human_lat if self.config.use_human else None), first_lat

    def prepare_latents(self, shape: tuple[int, ...], seeds: list[int]) -> torch.Tensor:
        noise = [torch.randn(shape, generator=torch.Generator().manual_seed(int(s)), dtype=torch.float32) for s in seeds]
        return torch.stack(noise).to(self.device)

    @torch.no_grad()
    def __call__(self, human: torch.Tensor, texts: list[str], seeds: list[int], first_frame: torch.Tensor | None = None,
                 steps: int | None = None, guidance: float | None = None, progress: bool = False) -> torch.Tensor:
        """human (B, T, H, W, 3) uint8, first_frame (B, H, W, 3) uint8 or None (h2r) -> (B, T, H, W, 3) uint8."""
        steps = int(steps or self.config.sample_steps)
        guidance = float(self.config.guidance if guidance is None else guidance)
        model = self.components.transformer
        dtype = model.dtype
        b, t, h, w, _ = human.shape
        shape = self.components.codec.latent_shape(t, h, w)
        human_lat, first_lat = self.encode_conditions(human, first_frame)
        if self.config.residual and human_lat is None:
            raise ValueError("a residual Mitty needs the human video (use_human=false does not apply)")
        text = self.encode_prompt(texts)
        cfg = guidance != 1.0
        if cfg:
            uncond = self.components.text_encoder.encode([""] * b).to(self.device)
            text = torch.cat([text, uncond.to(text.dtype)])
            human_lat = torch.cat([human_lat, human_lat]) if human_lat is not None else None
        cast = lambda x: None if x is None else x.to(dtype)  # noqa: E731
        scheduler = flow_scheduler(self.config.flow_shift, self.config.num_train_timesteps)
        scheduler.set_timesteps(steps, device=self.device)
        latents = self.prepare_latents(shape, seeds)
        fixed = first_lat is not None
        for timestep in tqdm(scheduler.timesteps, desc="mitty", leave=False, disable=not progress):
            if fixed:
                latents[:, :, :1] = first_lat
            x = torch.cat([latents, latents]) if cfg else latents
            v = model(cast(x), timestep.expand(x.shape[0]), cast(text), cast(human_lat), first_frame_fixed=fixed).float()
            if cfg:
                v_text, v_uncond = v.chunk(2)
                v = v_uncond + guidance * (v_text - v_uncond)
            latents = scheduler.step(v, timestep, latents, return_dict=False)[0]
        if fixed:
            latents[:, :, :1] = first_lat
        if self.config.residual:  # latents are the robot's difference from the human video
            delta = self.components.codec.decode_delta(latents)
            return (human.to(delta.device).float() + delta).round().clamp(0, 255).to(torch.uint8).cpu()
        return self.components.codec.decode(latents).cpu()
