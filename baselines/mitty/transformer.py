"""Mitty's in-context transformer: diffusers' ``WanTransformer3DModel`` run on one token sequence
[robot | clean human].

Everything inside is diffusers' own modules (``rope``, ``patch_embedding``, ``condition_embedder``,
``blocks``, ``norm_out``, ``proj_out``); this module only builds the in-context sequence:

- tokens: the robot latents through ``patch_embedding``; the human latents through a trainable copy
  of it (``cond_patch_embedding``, as in the released Mitty code);
- RoPE per segment with no offset: human tokens take exactly the target's (t, h, w) positions;
- per-token timesteps (Wan 2.2 TI2V's (B, seq) form): t for robot tokens, 0 for condition tokens;
- ``hi2r`` conditions as Wan 2.2 TI2V does (``first_frame_fixed``): the robot segment's first latent
  frame *is* the encoded first robot frame, clean, its tokens at timestep 0; the sampler keeps it
  fixed (:mod:`h2r_bench.baselines.mitty.pipeline`) and the trainer leaves it out of the loss;
- self-attention mask: ``mitty`` (the released code): a condition token sees only its own segment,
  a robot token sees everything; ``full`` (the paper's equations): every token sees every token.
  Cross-attention to the text is unchanged.

The mask travels to the attention processor inside the rotary-embedding argument (the only
per-call argument ``WanTransformerBlock`` forwards to self-attention), so it survives gradient
checkpointing's recomputation.
"""

from __future__ import annotations

import copy
from typing import NamedTuple

import torch
from diffusers.models.transformers.transformer_wan import WanAttnProcessor, WanTransformer3DModel

VARIANTS = ("mitty", "full")
LORA_TARGETS = ("to_q", "to_k", "to_v", "to_out.0")


class MaskedRotary(NamedTuple):
    cos: torch.Tensor
    sin: torch.Tensor
    mask: torch.Tensor | None  # (S, S) bool, True = may attend; None = full attention


class MittyAttnProcessor(WanAttnProcessor):
    """``WanAttnProcessor`` that takes its boolean self-attention mask from a `MaskedRotary`."""

    def __call__(self, attn, hidden_states, encoder_hidden_states=None, attention_mask=None, rotary_emb=None):
        if isinstance(rotary_emb, MaskedRotary):
            attention_mask = rotary_emb.mask
            rotary_emb = (rotary_emb.cos, rotary_emb.sin)
        return super().__call__(attn, hidden_states, encoder_hidden_states, attention_mask, rotary_emb)


class Segments(NamedTuple):
    """Token counts of [robot | human] (0 where a segment is absent) and of the robot's first latent frame."""

    robot: int
    human: int
    first_frame: int = 0  # robot tokens of latent frame 0 (the first ones of the robot segment)

    @property
    def total(self) -> int:
        return self.robot + self.human

    def ids(self) -> torch.Tensor:
        return torch.repeat_interleave(torch.arange(2), torch.tensor([self.robot, self.human]))


def attention_mask(segments: Segments, variant: str, device=None) -> torch.Tensor | None:
    """(S, S) bool for ``mitty`` (conditions see only their own segment, robot tokens see all); None for ``full``."""
    if variant == "full":
        return None
    if variant != "mitty":
        raise ValueError(f"attention variant must be one of {VARIANTS}, got {variant!r}")
    seg = segments.ids().to(device)
    return (seg[:, None] == seg[None, :]) | (seg[:, None] == 0)


class MittyTransformer(torch.nn.Module):
    """A Wan transformer plus the condition patch embedding; ``forward`` predicts the flow of the robot latents."""

    def __init__(self, wan: WanTransformer3DModel, variant: str = "mitty", cond_patch_embedding: torch.nn.Conv3d | None = None,
                 sigma_data: float | None = None, num_train_timesteps: int = 1000):
        super().__init__()
        if variant not in VARIANTS:
            raise ValueError(f"attention variant must be one of {VARIANTS}, got {variant!r}")
        self.wan = wan
        self.variant = variant
        self.sigma_data = sigma_data  # EDM-style output skip (`c_skip`), tiny model only
        self.num_train_timesteps = num_train_timesteps
        self.cond_patch_embedding = cond_patch_embedding if cond_patch_embedding is not None else copy.deepcopy(wan.patch_embedding)
        for block in wan.blocks:
            block.attn1.set_processor(MittyAttnProcessor())

    @property
    def dtype(self) -> torch.dtype:
        return self.wan.dtype

    def _embed(self, conv: torch.nn.Conv3d, latents: torch.Tensor) -> tuple[torch.Tensor, tuple[torch.Tensor, torch.Tensor]]:
        cos, sin = self.wan.rope(latents)
        tokens = conv(latents.to(conv.weight.dtype)).flatten(2).transpose(1, 2)
        return tokens, (cos, sin)

    def sequence(self, noisy: torch.Tensor, human: torch.Tensor | None, first_frame_fixed: bool = False):
        """Tokens (B, S, D), RoPE (cos, sin) (1, S, 1, d) and the `Segments` of the in-context sequence."""
        parts = [self._embed(self.wan.patch_embedding, noisy)]
        if human is not None:
            if human.shape != noisy.shape:
                raise ValueError(f"human latents {tuple(human.shape)} must match robot latents {tuple(noisy.shape)}")
            parts.append(self._embed(self.cond_patch_embedding, human))
        n = [p[0].shape[1] for p in parts]
        p_t, p_h, p_w = self.wan.config.patch_size
        per_frame = (noisy.shape[3] // p_h) * (noisy.shape[4] // p_w)
        segments = Segments(n[0], n[1] if human is not None else 0, per_frame if first_frame_fixed else 0)
        tokens = torch.cat([p[0] for p in parts], dim=1).contiguous()
        cos = torch.cat([p[1][0] for p in parts], dim=1)
        sin = torch.cat([p[1][1] for p in parts], dim=1)
        return tokens, (cos, sin), segments

    @staticmethod
    def token_timesteps(timestep: torch.Tensor, segments: Segments) -> torch.Tensor:
        """(B, S): the diffusion timestep for robot tokens, 0 for condition tokens and a fixed first frame."""
        b = timestep.shape[0]
        t = timestep.float().view(b, 1).expand(b, segments.robot).clone()
        t[:, : segments.first_frame] = 0.0
        return torch.cat([t, t.new_zeros(b, segments.human)], dim=1)

    def encode_sequence(self, noisy: torch.Tensor, timestep: torch.Tensor, text: torch.Tensor,
                        human: torch.Tensor | None = None, first_frame_fixed: bool = False):
        """The blocks over the whole in-context sequence: hidden (B, S, D), temb (B, S, D) and the `Segments`."""
        w = self.wan
        tokens, (cos, sin), seg = self.sequence(noisy, human, first_frame_fixed)
        ts = self.token_timesteps(timestep.to(noisy.device), seg)
        temb, proj, context, _ = w.condition_embedder(ts.flatten(), text.to(tokens.dtype), None, timestep_seq_len=seg.total)
        proj = proj.unflatten(2, (6, -1))
        rotary = MaskedRotary(cos, sin, attention_mask(seg, self.variant, tokens.device))
        hidden = tokens
        for block in w.blocks:
            if torch.is_grad_enabled() and w.gradient_checkpointing:
                hidden = w._gradient_checkpointing_func(block, hidden, context, proj, rotary)
            else:
                hidden = block(hidden, context, proj, rotary)
        return hidden, temb, seg

    def forward(self, noisy: torch.Tensor, timestep: torch.Tensor, text: torch.Tensor,
                human: torch.Tensor | None = None, first_frame_fixed: bool = False) -> torch.Tensor:
        """noisy, human (B, C, F, H, W); timestep (B,); text (B, L, text_dim) -> flow (B, C, F, H, W).

        ``first_frame_fixed`` (hi2r): ``noisy[:, :, 0]`` is the clean latent of the given first robot frame; its
        tokens get timestep 0 and the flow predicted for it is meaningless (the caller keeps that frame)."""
        w = self.wan
        b, _, f, h, wd = noisy.shape
        p_t, p_h, p_w = w.config.patch_size
        hidden, temb, seg = self.encode_sequence(noisy, timestep, text, human, first_frame_fixed)
        hidden, temb = hidden[:, : seg.robot], temb[:, : seg.robot]  # only the robot tokens are decoded
        shift, scale = (w.scale_shift_table.unsqueeze(0).to(temb.device) + temb.unsqueeze(2)).chunk(2, dim=2)
        hidden = (w.norm_out(hidden.float()) * (1 + scale.squeeze(2)) + shift.squeeze(2)).type_as(hidden)
        hidden = w.proj_out(hidden)
        hidden = hidden.reshape(b, f // p_t, h // p_h, wd // p_w, p_t, p_h, p_w, -1).permute(0, 7, 1, 4, 2, 5, 3, 6)
        flow = hidden.flatten(6, 7).flatten(4, 5).flatten(2, 3)
        if self.sigma_data is None:
            return flow
        sigma = timestep.to(noisy.device, torch.float32).view(-1, 1, 1, 1, 1) / self.num_train_timesteps  # t = sigma x T
        return flow + c_skip(sigma, self.sigma_data).to(flow.dtype) * noisy


def c_skip(sigma: torch.Tensor, sigma_data: float) -> torch.Tensor:
    """The best linear predictor of the flow from x_t: Cov(noise - x0, x_t) / Var(x_t) for x_t = (1 - sigma) x0 + sigma noise,
    x0 of standard deviation ``sigma_data`` and unit noise; 1 at sigma = 1 (pass the noise on), -1 at sigma = 0."""
    s2 = sigma_data**2
    return (sigma - (1 - sigma) * s2) / ((1 - sigma) ** 2 * s2 + sigma**2)


def tiny_wan_config(**overrides) -> dict:
    """The tiny default: Wan 2.2 TI2V's architecture (48 latent channels, patch (1, 2, 2)) at a few M parameters."""
    config = dict(patch_size=(1, 2, 2), num_attention_heads=4, attention_head_dim=32, in_channels=48, out_channels=48,
                  text_dim=64, freq_dim=256, ffn_dim=512, num_layers=6, cross_attn_norm=True,
                  qk_norm="rms_norm_across_heads", eps=1e-6, rope_max_seq_len=1024)
    config.update(overrides)
    return config


# Wan2.2-TI2V-5B-Diffusers/transformer/config.json (the architecture; weights come from a local dir).
TI2V_5B_CONFIG = dict(patch_size=(1, 2, 2), num_attention_heads=24, attention_head_dim=128, in_channels=48,
                      out_channels=48, text_dim=4096, freq_dim=256, ffn_dim=14336, num_layers=30, cross_attn_norm=True,
                      qk_norm="rms_norm_across_heads", eps=1e-6, rope_max_seq_len=1024)
