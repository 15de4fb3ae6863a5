"""Latent codecs: what turns a 41-frame clip into the Wan 2.2 TI2V latent grid and back.

``PatchPCACodec`` is the tiny default: a *linear* codec (PCA) on spatio-temporal patches with the
TI2V-5B VAE's compression, so the token grid is the real one. Like Wan's causal VAE, frame 0 is
coded on its own (one 16 x 16 x 3 patch -> 48 channels) and every later group of 4 frames as one
4 x 16 x 16 x 3 patch -> 48 channels: 41 x 224 x 416 -> 48 x 11 x 14 x 26 (1,001 tokens at Wan's
(1, 2, 2) patch size). It is fitted in about a minute on a training split and is the quality
ceiling of the tiny model (its reconstruction PSNR is measured in benchmarks/bench_mitty.py).
``WanVAECodec`` wraps diffusers' ``AutoencoderKLWan`` for the real model, with the same interface.

Both take videos (B, T, H, W, 3) uint8 and return latents (B, C, T', H', W') normalised per channel
(Wan's ``latents_mean`` / ``latents_std`` convention), and decode back to uint8.
"""

from __future__ import annotations

import torch
from diffusers.configuration_utils import ConfigMixin, register_to_config
from diffusers.models.modeling_utils import ModelMixin


class PatchPCACodec(ModelMixin, ConfigMixin):
    """Linear patch codec: frame 0 alone, then groups of ``patch_t`` frames, ``patch_hw`` pixels square."""

    @register_to_config
    def __init__(self, latent_channels: int = 48, patch_t: int = 4, patch_hw: int = 16, fitted_on: str = ""):
        super().__init__()
        d0, d = patch_hw * patch_hw * 3, patch_t * patch_hw * patch_hw * 3
        self.register_buffer("mean0", torch.zeros(d0))
        self.register_buffer("basis0", torch.zeros(latent_channels, d0))
        self.register_buffer("mean", torch.zeros(d))
        self.register_buffer("basis", torch.zeros(latent_channels, d))
        self.register_buffer("latents_mean", torch.zeros(latent_channels))
        self.register_buffer("latents_std", torch.ones(latent_channels))

    # -- patches <-> pixels -------------------------------------------------------------------------------
    def latent_shape(self, num_frames: int, height: int, width: int) -> tuple[int, int, int, int]:
        c = self.config
        if (num_frames - 1) % c.patch_t or height % c.patch_hw or width % c.patch_hw:
            raise ValueError(f"clip {num_frames}x{height}x{width} does not fit patches 1+{c.patch_t}k x {c.patch_hw}")
        return c.latent_channels, 1 + (num_frames - 1) // c.patch_t, height // c.patch_hw, width // c.patch_hw

    def _patches(self, video: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(B, T, H, W, 3) float in [-1, 1] -> first (B, h, w, d0), rest (B, k, h, w, d)."""
        c = self.config
        b, t, hh, ww, _ = video.shape
        p, h, w, k = c.patch_hw, hh // c.patch_hw, ww // c.patch_hw, (t - 1) // c.patch_t
        first = video[:, 0].reshape(b, h, p, w, p, 3).permute(0, 1, 3, 2, 4, 5).reshape(b, h, w, -1)
        rest = video[:, 1:].reshape(b, k, c.patch_t, h, p, w, p, 3).permute(0, 1, 3, 5, 2, 4, 6, 7)
        return first, rest.reshape(b, k, h, w, c.patch_t * p * p * 3)

    def _unpatch(self, first: torch.Tensor, rest: torch.Tensor) -> torch.Tensor:
        c = self.config
        b, h, w, _ = first.shape
        p, k = c.patch_hw, rest.shape[1]
        f0 = first.reshape(b, h, w, p, p, 3).permute(0, 1, 3, 2, 4, 5).reshape(b, 1, h * p, w * p, 3)
        fr = rest.reshape(b, k, h, w, c.patch_t, p, p, 3).permute(0, 1, 4, 2, 5, 3, 6, 7).reshape(b, k * c.patch_t, h * p, w * p, 3)
        return torch.cat([f0, fr], dim=1)

    # -- codec --------------------------------------------------------------------------------------------
    @torch.no_grad()
    def encode(self, video: torch.Tensor) -> torch.Tensor:
        """(B, T, H, W, 3) uint8 -> normalised latents (B, C, 1 + (T-1)/patch_t, H/p, W/p) float32."""
        self.latent_shape(video.shape[1], video.shape[2], video.shape[3])
        x = video.to(self.mean.device, torch.float32) / 127.5 - 1.0
        first, rest = self._patches(x)
        z0 = (first - self.mean0) @ self.basis0.T  # (B, h, w, C)
        z = (rest - self.mean) @ self.basis.T  # (B, k, h, w, C)
        lat = torch.cat([z0[:, None], z], dim=1).permute(0, 4, 1, 2, 3)  # (B, C, 1+k, h, w)
        return (lat - self.latents_mean.view(1, -1, 1, 1, 1)) / self.latents_std.view(1, -1, 1, 1, 1)

    @torch.no_grad()
    def decode(self, latents: torch.Tensor) -> torch.Tensor:
        """Normalised latents -> (B, T, H, W, 3) uint8."""
        lat = latents.to(self.mean.device, torch.float32)
        lat = lat * self.latents_std.view(1, -1, 1, 1, 1) + self.latents_mean.view(1, -1, 1, 1, 1)
        z = lat.permute(0, 2, 3, 4, 1)  # (B, 1+k, h, w, C)
        first = z[:, 0] @ self.basis0 + self.mean0
        rest = z[:, 1:] @ self.basis + self.mean
        video = self._unpatch(first, rest)
        return ((video.clamp(-1, 1) + 1) * 127.5).round().to(torch.uint8)

    @torch.no_grad()
    def decode_delta(self, delta: torch.Tensor) -> torch.Tensor:
        """The pixel change (B, T, H, W, 3) float in [-255, 255] that a change ``delta`` of normalised latents makes.

        The codec is linear, so ``decode(a + delta) - decode(a) == decode_delta(delta)`` before rounding and clamping.
        """
        lat = delta.to(self.mean.device, torch.float32) * self.latents_std.view(1, -1, 1, 1, 1)
        z = lat.permute(0, 2, 3, 4, 1)
        return self._unpatch(z[:, 0] @ self.basis0, z[:, 1:] @ self.basis) * 127.5

    @torch.no_grad()
    def fit(self, videos, max_patches_per_video: int = 800, seed: int = 0) -> PatchPCACodec:
        """PCA of the patches of ``videos`` (an iterable of (T, H, W, 3) uint8 arrays or tensors).

        Covariances are accumulated in float64 over a seeded random subset of each video's patches;
        the basis is the top ``latent_channels`` eigenvectors; latent statistics are then measured
        on the same videos so that latents are zero-mean, unit-variance per channel.
        """
        gen = torch.Generator().manual_seed(seed)
        stats = {"first": [0, 0.0, 0.0], "rest": [0, 0.0, 0.0]}  # count, sum, sum of outer products
        kept = []
        for video in videos:
            v = torch.as_tensor(video)[None].float() / 127.5 - 1.0
            first, rest = self._patches(v)
            kept.append(torch.as_tensor(video))
            for name, p in (("first", first.reshape(-1, first.shape[-1])), ("rest", rest.reshape(-1, rest.shape[-1]))):
                if len(p) > max_patches_per_video:
                    p = p[torch.randperm(len(p), generator=gen)[:max_patches_per_video]]
                s = stats[name]
                s[0] += len(p)
                s[1] = s[1] + p.double().sum(0)
                s[2] = s[2] + (p.T @ p).double()
        if not kept:
            raise ValueError("PatchPCACodec.fit needs at least one video")
        for name, mean_buf, basis_buf in (("first", self.mean0, self.basis0), ("rest", self.mean, self.basis)):
            n, s1, s2 = stats[name]
            mu = s1 / n
            cov = s2 / n - torch.outer(mu, mu)
            _, vecs = torch.linalg.eigh(cov)  # ascending
            top = vecs[:, -self.config.latent_channels:].flip(1).T  # (C, d), largest first
            mean_buf.copy_(mu.float())
            basis_buf.copy_(top.float())
        self.latents_mean.zero_()
        self.latents_std.fill_(1.0)
        lat = torch.cat([self.encode(v[None]) for v in kept[: min(len(kept), 32)]])
        self.latents_mean.copy_(lat.mean(dim=(0, 2, 3, 4)))
        self.latents_std.copy_(lat.std(dim=(0, 2, 3, 4)).clamp_min(1e-6))
        return self


class WanVAECodec(torch.nn.Module):
    """diffusers' ``AutoencoderKLWan`` (the real TI2V-5B VAE) behind the codec interface."""

    def __init__(self, vae):
        super().__init__()
        self.vae = vae
        cfg = vae.config
        self.register_buffer("latents_mean", torch.tensor(cfg.latents_mean).view(1, -1, 1, 1, 1), persistent=False)
        self.register_buffer("latents_std", torch.tensor(cfg.latents_std).view(1, -1, 1, 1, 1), persistent=False)

    @property
    def config(self):
        return self.vae.config

    def latent_shape(self, num_frames: int, height: int, width: int) -> tuple[int, int, int, int]:
        t, s = self.vae.config.scale_factor_temporal, self.vae.config.scale_factor_spatial
        return self.vae.config.z_dim, 1 + (num_frames - 1) // t, height // s, width // s

    @torch.no_grad()
    def encode(self, video: torch.Tensor) -> torch.Tensor:
        p = next(self.vae.parameters())
        x = (video.to(p.device, p.dtype) / 127.5 - 1.0).permute(0, 4, 1, 2, 3)  # (B, 3, T, H, W)
        lat = self.vae.encode(x).latent_dist.mode().float()
        return (lat - self.latents_mean.to(lat.device)) / self.latents_std.to(lat.device)

    @torch.no_grad()
    def decode(self, latents: torch.Tensor) -> torch.Tensor:
        p = next(self.vae.parameters())
        lat = latents.float() * self.latents_std.to(latents.device) + self.latents_mean.to(latents.device)
        video = self.vae.decode(lat.to(p.dtype), return_dict=False)[0]  # (B, 3, T, H, W) in [-1, 1]
        return ((video.float().clamp(-1, 1) + 1) * 127.5).round().to(torch.uint8).permute(0, 2, 3, 4, 1)
