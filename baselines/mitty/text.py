"""Text encoders: the task text -> the cross-attention context of the Wan transformer.

``HashTextEncoder`` is the tiny default and is exactly what its name says: lower-cased words hashed
(CRC-32) into a fixed vocabulary, a trainable embedding per bucket, zeros for padding and for the
empty text (the dropped-text / unconditional case). It knows nothing about language; in the
simulated splits the task text names the task, which is all it has to carry. ``UMT5TextEncoder``
is the real path: Wan's UMT5-XXL from a diffusers Wan 2.2 directory, padded to 512 tokens with
zeros as diffusers' ``WanPipeline`` does.
"""

from __future__ import annotations

import re
import zlib

import torch
from diffusers.configuration_utils import ConfigMixin, register_to_config
from diffusers.models.modeling_utils import ModelMixin

_WORD = re.compile(r"[a-z0-9]+")


class HashTextEncoder(ModelMixin, ConfigMixin):
    """Hashed bag-of-words-in-order embedding (tiny model only; not a language model)."""

    @register_to_config
    def __init__(self, vocab_size: int = 1024, dim: int = 64, max_length: int = 16):
        super().__init__()
        self.embedding = torch.nn.Embedding(vocab_size, dim)
        torch.nn.init.normal_(self.embedding.weight, std=1.0)

    def tokenize(self, texts: list[str]) -> torch.Tensor:
        """(B, max_length) int64 ids, 0 = padding; ids are 1 + crc32(word) mod (vocab_size - 1)."""
        c = self.config
        ids = torch.zeros(len(texts), c.max_length, dtype=torch.long)
        for i, text in enumerate(texts):
            words = _WORD.findall(text.lower())[: c.max_length]
            for j, word in enumerate(words):
                ids[i, j] = 1 + zlib.crc32(word.encode()) % (c.vocab_size - 1)
        return ids

    def forward(self, ids: torch.Tensor) -> torch.Tensor:
        ids = ids.to(self.embedding.weight.device)
        return self.embedding(ids) * (ids > 0).unsqueeze(-1).to(self.embedding.weight.dtype)

    def encode(self, texts: list[str]) -> torch.Tensor:
        return self(self.tokenize(texts))


class UMT5TextEncoder(torch.nn.Module):
    """Wan's UMT5 encoder and tokenizer (frozen), as in diffusers' ``WanPipeline._get_t5_prompt_embeds``."""

    def __init__(self, text_encoder, tokenizer, max_length: int = 512):
        super().__init__()
        self.text_encoder = text_encoder
        self.tokenizer = tokenizer
        self.max_length = max_length

    def tokenize(self, texts: list[str]) -> torch.Tensor:
        out = self.tokenizer(texts, padding="max_length", max_length=self.max_length, truncation=True,
                             add_special_tokens=True, return_attention_mask=True, return_tensors="pt")
        return torch.stack([out.input_ids, out.attention_mask], dim=1)  # (B, 2, L)

    @torch.no_grad()
    def forward(self, ids: torch.Tensor) -> torch.Tensor:
        device = next(self.text_encoder.parameters()).device
        input_ids, mask = ids[:, 0].to(device), ids[:, 1].to(device)
        hidden = self.text_encoder(input_ids, mask).last_hidden_state
        lengths = mask.sum(dim=1)
        out = torch.zeros_like(hidden)
        for i, n in enumerate(lengths.tolist()):
            out[i, :n] = hidden[i, :n]
        return out

    def encode(self, texts: list[str]) -> torch.Tensor:
        return self(self.tokenize(texts))
