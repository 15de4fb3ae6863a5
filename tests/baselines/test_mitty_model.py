"""Mitty's in-context transformer on tiny random configs: mask, RoPE, timesteps, segments, LoRA."""

from __future__ import annotations

import pytest
import torch
from diffusers import WanTransformer3DModel

from h2r_bench.baselines.mitty.transformer import (LORA_TARGETS, TI2V_5B_CONFIG, MittyTransformer, Segments,
                                                   attention_mask, tiny_wan_config)
from h2r_bench.baselines.mitty.weights import add_lora, load_lora, save_lora

C, F, H, W = 8, 3, 4, 6  # latent grid of the tests: 3 x 2 x 3 = 18 tokens per video at patch (1, 2, 2)


def tiny_wan(seed: int = 0) -> WanTransformer3DModel:
    torch.manual_seed(seed)
    return WanTransformer3DModel(**tiny_wan_config(num_attention_heads=2, attention_head_dim=12, in_channels=C,
                                                   out_channels=C, text_dim=16, ffn_dim=32, num_layers=2, freq_dim=32))


def inputs(seed: int = 1, batch: int = 1):
    g = torch.Generator().manual_seed(seed)
    return dict(noisy=torch.randn(batch, C, F, H, W, generator=g), timestep=torch.full((batch,), 700.0),
                text=torch.randn(batch, 5, 16, generator=g), human=torch.randn(batch, C, F, H, W, generator=g),
                first_frame_fixed=True)


@torch.no_grad()
def hidden(model, x):
    return model.encode_sequence(**x)[0]


@pytest.mark.parametrize("variant", ["mitty", "full"])
def test_mask_human_tokens_see_only_human_tokens(variant):
    model = MittyTransformer(tiny_wan(), variant).eval()
    x = inputs()
    seg = Segments(18, 18, 6)
    base = hidden(model, x)
    assert model.sequence(x["noisy"], x["human"], True)[2] == seg
    robot_changed = dict(x, noisy=x["noisy"].clone())
    robot_changed["noisy"][..., 0, 0] += 3.0  # one robot token
    after = hidden(model, robot_changed)
    human_slice = slice(seg.robot, seg.robot + seg.human)
    human_moved = (after[:, human_slice] - base[:, human_slice]).abs().max().item()
    human_changed = dict(x, human=x["human"].clone())
    human_changed["human"][..., 0, 0] += 3.0  # one human token
    robot_moved = (model(**human_changed) - model(**x)).abs().max().item()
    assert robot_moved > 1e-4  # robot tokens always see the human tokens
    if variant == "mitty":
        assert human_moved == 0.0
    else:
        assert human_moved > 1e-4


def test_attention_mask_layout():
    seg = Segments(3, 2, 1)
    mask = attention_mask(seg, "mitty")
    assert mask.shape == (5, 5) and mask[:3].all()  # robot rows (the fixed first frame's too) see everything
    assert mask[3:5, 3:5].all() and not mask[3:5, :3].any()
    assert attention_mask(seg, "full") is None
    with pytest.raises(ValueError, match="variant"):
        attention_mask(seg, "causal")


def test_rope_positions_shared_between_robot_and_human_tokens():
    model = MittyTransformer(tiny_wan())
    x = inputs()
    _, (cos, sin), seg = model.sequence(x["noisy"], x["human"])
    assert seg == Segments(18, 18, 0)
    robot, human = cos[:, :18], cos[:, 18:36]
    assert torch.equal(robot, human) and torch.equal(sin[:, :18], sin[:, 18:36])
    assert not torch.equal(robot[:, :6], robot[:, 6:12])  # positions do differ across frames


@pytest.mark.parametrize("fixed", [False, True])
def test_condition_tokens_and_a_fixed_first_frame_get_timestep_zero(monkeypatch, fixed):
    model = MittyTransformer(tiny_wan())
    seen = {}
    original = model.wan.condition_embedder.forward

    def spy(timestep, *args, **kwargs):
        seen["t"] = timestep.clone()
        seen["len"] = kwargs.get("timestep_seq_len")
        return original(timestep, *args, **kwargs)

    monkeypatch.setattr(model.wan.condition_embedder, "forward", spy)
    x = dict(inputs(batch=2), first_frame_fixed=fixed)
    x["timestep"] = torch.tensor([700.0, 250.0])
    with torch.no_grad():
        model(**x)
    t = seen["t"].view(2, seen["len"])
    assert seen["len"] == 18 + 18
    first = 6 if fixed else 0  # the robot tokens of latent frame 0 (2 x 3 per latent frame)
    assert (t[:, :first] == 0).all()
    assert torch.equal(t[:, first:18], torch.tensor([[700.0], [250.0]]).expand(2, 18 - first))
    assert (t[:, 18:] == 0).all()


def test_hi2r_first_latent_frame_conditions_the_rest():
    """TI2V conditioning: with first_frame_fixed the first latent frame is a clean condition that changes the flow of
    the later frames; the w/o-human ablation drops the human segment."""
    model = MittyTransformer(tiny_wan())
    x = inputs()
    changed = dict(x, noisy=x["noisy"].clone())
    changed["noisy"][:, :, 0] += 1.0
    with torch.no_grad():
        a, b = model(**x), model(**changed)
    assert a.shape == x["noisy"].shape
    assert (a[:, :, 1:] - b[:, :, 1:]).abs().max() > 1e-4
    _, _, no_human = model.sequence(x["noisy"], None)
    assert no_human == Segments(18, 0, 0)


def test_real_config_lora_targets_exactly_four_modules():
    from peft.tuners.lora import LoraLayer

    with torch.device("meta"):
        wan = WanTransformer3DModel(**TI2V_5B_CONFIG)
    add_lora(wan, {"r": 96, "alpha": 96, "target_modules": list(LORA_TARGETS)})
    wrapped = {name for name, module in wan.named_modules() if isinstance(module, LoraLayer)}
    assert {name.split(".", 3)[-1] for name in wrapped} == {"to_q", "to_k", "to_v", "to_out.0"}
    assert {name.split(".")[2] for name in wrapped} == {"attn1", "attn2"}
    assert len(wrapped) == TI2V_5B_CONFIG["num_layers"] * 2 * 4
    cfg = wan.peft_config["default"]
    assert cfg.r == 96 and cfg.lora_alpha == 96 and set(cfg.target_modules) == set(LORA_TARGETS)
    assert wan.config.num_attention_heads * wan.config.attention_head_dim == 3072  # the TI2V-5B width


def test_lora_save_load_bit_identical(tmp_path):
    wan = tiny_wan(seed=3)
    add_lora(wan, {"r": 4, "alpha": 4, "target_modules": list(LORA_TARGETS)})
    with torch.no_grad():
        for name, p in wan.named_parameters():
            if "lora_" in name:
                p.copy_(torch.randn_like(p) * 0.1)  # lora_B starts at zero: make the adapter matter
    model = MittyTransformer(wan).eval()
    x = inputs()
    with torch.no_grad():
        before = model(**x)
    save_lora(wan, tmp_path)
    assert (tmp_path / "adapter_config.json").is_file() and (tmp_path / "adapter_model.safetensors").is_file()
    fresh = tiny_wan(seed=3)  # same base weights, no adapter
    load_lora(fresh, tmp_path)
    reloaded = MittyTransformer(fresh, cond_patch_embedding=model.cond_patch_embedding).eval()
    with torch.no_grad():
        after = reloaded(**x)
        plain = MittyTransformer(tiny_wan(seed=3), cond_patch_embedding=model.cond_patch_embedding).eval()(**x)
    assert torch.equal(before, after)
    assert (plain - before).abs().max() > 1e-4  # the loaded LoRA is what makes them equal


def test_patch_codec_grid_round_trip_and_linear_delta():
    from h2r_bench.baselines.mitty.codec import PatchPCACodec

    g = torch.Generator().manual_seed(0)
    videos = [(128 + torch.randn(9, 32, 48, 3, generator=g) * 20).clamp(0, 255).to(torch.uint8) for _ in range(3)]
    codec = PatchPCACodec(latent_channels=8, patch_t=4, patch_hw=16).fit(videos)
    lat = codec.encode(videos[0][None])
    assert lat.shape == (1, 8, 3, 2, 3) == (1, *codec.latent_shape(9, 32, 48))
    assert codec.decode(lat).shape == (1, 9, 32, 48, 3)
    assert codec.encode(videos[0][:1][None]).shape == (1, 8, 1, 2, 3)  # a first frame alone: one latent frame
    delta = torch.randn(lat.shape, generator=g) * 0.1
    summed = codec.decode(lat + delta).float()
    split = (codec.decode(lat).float() + codec.decode_delta(delta)).round().clamp(0, 255)
    assert (summed - split).abs().max() <= 1.0  # linear: decoding a latent change = the pixel change


def test_c_skip_is_the_best_linear_flow_predictor_and_wraps_the_output():
    """c_skip(sigma) minimises E|noise - x0 - c x_t|^2 (checked against least squares on samples), passes the noise on
    at sigma = 1 and returns -x0 at sigma = 0; a sigma_data transformer adds exactly c_skip x_t to the plain output."""
    from h2r_bench.baselines.mitty.config import MittyConfigError, ModelConfig
    from h2r_bench.baselines.mitty.transformer import c_skip

    gen = torch.Generator().manual_seed(0)
    x0, noise = 0.9 * torch.randn(200_000, generator=gen, dtype=torch.float64), torch.randn(200_000, generator=gen, dtype=torch.float64)
    for s in (0.05, 0.3, 0.6, 0.95):
        xt = (1 - s) * x0 + s * noise
        best = float((xt * (noise - x0)).sum() / (xt * xt).sum())
        assert float(c_skip(torch.tensor(s, dtype=torch.float64), 0.9)) == pytest.approx(best, abs=0.01)
    assert float(c_skip(torch.tensor(1.0), 0.9)) == pytest.approx(1.0)
    assert float(c_skip(torch.tensor(0.0), 0.9)) == pytest.approx(-1.0)

    plain, skipped = MittyTransformer(tiny_wan()), MittyTransformer(tiny_wan(), sigma_data=0.9)
    x = dict(inputs(), first_frame_fixed=False)
    with torch.no_grad():
        diff = skipped(**x) - plain(**x)
    expected = c_skip(x["timestep"].view(-1, 1, 1, 1, 1) / 1000, 0.9) * x["noisy"]
    torch.testing.assert_close(diff, expected, atol=1e-5, rtol=1e-4)
    with pytest.raises(MittyConfigError, match="sigma_data"):
        ModelConfig(kind="wan", base="x", sigma_data=0.9)


@pytest.mark.parametrize("damage, why", [
    ("garbage", "not a readable safetensors file"),
    ("corrupt", "not a readable safetensors file"),
    ("foreign", r"not the weights of this WanTransformer3DModel: \d+ missing keys \(blocks\.0\."),
    ("shapes", "other shapes for"),
])
def test_weights_that_are_not_mittys_name_the_file_and_the_keys(tmp_path, capsys, damage, why):
    """`run --model mitty --model-arg weights=DIR` with a damaged transformer file (issue 23): one line, no traceback."""
    import shutil

    import torch
    from safetensors.torch import load_file, save_file

    from h2r_bench.baselines.mitty.weights import SHIPPED
    from h2r_bench.cli.main import main

    weights = tmp_path / "w"
    shutil.copytree(SHIPPED, weights)
    f = weights / "transformer" / "diffusion_pytorch_model.safetensors"
    if damage == "garbage":
        f.write_bytes(b"not weights at all" * 100)
    elif damage == "corrupt":
        f.write_bytes(f.read_bytes()[: f.stat().st_size // 2])
    elif damage == "foreign":  # another model's file: the codec's weights
        shutil.copy(weights / "codec" / "diffusion_pytorch_model.safetensors", f)
    else:
        state = load_file(str(f))
        key = sorted(state)[0]
        state[key] = torch.zeros(*(n + 1 for n in state[key].shape))
        save_file(state, str(f))
    assert main(["run", "--model", "mitty", "--model-arg", f"weights={weights}", "--out", str(tmp_path / "run"),
                 "--no-progress"]) == 2
    err = capsys.readouterr().err
    errors = [line for line in err.strip().splitlines() if not line.startswith("INFO ")]  # the run folder's line
    assert str(f) in err and "Traceback" not in err and len(errors) == 1, err
    assert __import__("re").search(why, err), err


def test_the_steps_help_names_the_shipped_checkpoints_default():
    """issue 30: `models` said Mitty's steps default is 10; the shipped checkpoint samples with its own sample_steps."""
    import json

    from h2r_bench.baselines.mitty.adapter import Mitty
    from h2r_bench.baselines.mitty.weights import SHIPPED

    steps = json.loads((SHIPPED / "mitty.json").read_text())["sample_steps"]
    assert f"{steps} for the shipped tiny one" in Mitty.options["steps"].help
