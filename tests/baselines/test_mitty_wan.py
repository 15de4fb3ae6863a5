"""The real-model path on a tiny random diffusers-format Wan 2.2 directory: load, LoRA + extras round trip."""

from __future__ import annotations

import json

import pytest
import torch

from h2r_bench.baselines.mitty.config import ModelConfig, MittyConfigError, default_lora
from h2r_bench.baselines.mitty.weights import add_lora, build_wan, load_components, save_components

pytestmark = pytest.mark.slow  # builds and reloads transformers' UMT5 and diffusers' VAE (about a minute on 2 busy cores)


@pytest.fixture(scope="module")
def wan_dir(tmp_path_factory):
    from diffusers import AutoencoderKLWan, WanTransformer3DModel
    from tokenizers import Tokenizer, models, pre_tokenizers
    from transformers import PreTrainedTokenizerFast, UMT5Config, UMT5EncoderModel

    d = tmp_path_factory.mktemp("wan")
    torch.manual_seed(0)
    WanTransformer3DModel(patch_size=(1, 2, 2), num_attention_heads=2, attention_head_dim=12, in_channels=48, out_channels=48,
                          text_dim=16, freq_dim=32, ffn_dim=32, num_layers=2).save_pretrained(d / "transformer")
    AutoencoderKLWan(base_dim=8, decoder_base_dim=8, z_dim=48, dim_mult=[1, 1, 1, 1], num_res_blocks=1, is_residual=True,
                     in_channels=12, out_channels=12, patch_size=2, scale_factor_spatial=16, scale_factor_temporal=4,
                     latents_mean=[0.0] * 48, latents_std=[1.0] * 48).save_pretrained(d / "vae")
    UMT5EncoderModel(UMT5Config(vocab_size=64, d_model=16, d_kv=8, d_ff=32, num_layers=1, num_heads=2)).save_pretrained(d / "text_encoder")
    vocab = {"<pad>": 0, "</s>": 1, "<unk>": 2, **{w: i + 3 for i, w in enumerate("pick up the cube".split())}}
    tok = Tokenizer(models.WordLevel(vocab, unk_token="<unk>"))
    tok.pre_tokenizer = pre_tokenizers.Whitespace()
    PreTrainedTokenizerFast(tokenizer_object=tok, pad_token="<pad>", eos_token="</s>", unk_token="<unk>").save_pretrained(d / "tokenizer")
    (d / "model_index.json").write_text(json.dumps({"_class_name": "WanPipeline"}))
    return d


def test_bare_wan_dir_loads_as_untrained_mitty(wan_dir):
    comps = load_components(wan_dir, dtype=torch.float32)
    assert "untrained" in comps.source and comps.config.kind == "wan" and comps.config.lora is None
    text = comps.text_encoder.encode(["pick up the cube", ""])
    assert text.shape == (2, 512, 16) and text[1, 1:].abs().sum() == 0  # zero padding past the tokens, as WanPipeline
    lat = comps.codec.encode(torch.zeros(1, 5, 32, 48, 3, dtype=torch.uint8))
    assert lat.shape == (1, 48, 2, 2, 3)


def test_lora_and_extras_round_trip_on_a_wan_base(wan_dir, tmp_path):
    comps = build_wan(ModelConfig(kind="wan", lora=default_lora()), wan_dir, torch.float32)  # LoRA r = alpha = 96 added
    assert comps.transformer.wan.peft_config["default"].r == 96
    with torch.no_grad():
        for name, p in comps.transformer.named_parameters():
            if "lora_B" in name or name.startswith("cond_patch_embedding"):
                p.add_(torch.randn_like(p) * 0.05)
    g = torch.Generator().manual_seed(0)
    x = dict(noisy=torch.randn(1, 48, 2, 2, 4, generator=g), timestep=torch.tensor([500.0]),
             text=torch.randn(1, 512, 16, generator=g), human=torch.randn(1, 48, 2, 2, 4, generator=g),
             first=torch.randn(1, 48, 1, 2, 4, generator=g))
    with torch.no_grad():
        before = comps.transformer.eval()(**x)
    save_components(comps, tmp_path / "lora")
    names = {p.name for p in (tmp_path / "lora").iterdir()}
    assert {"mitty.json", "adapter_config.json", "adapter_model.safetensors", "extras.safetensors"} <= names
    assert "transformer" not in names  # the base weights are not copied
    loaded = load_components(tmp_path / "lora", dtype=torch.float32)
    with torch.no_grad():
        after = loaded.transformer.eval()(**x)
    assert torch.equal(before, after)
    with pytest.raises(MittyConfigError, match="not a diffusers-format Wan 2.2 directory"):
        load_components(tmp_path / "lora", base=tmp_path)
