"""Mitty's trainer and adapter end to end on sim-h2r/tiny: train 2 steps, load the checkpoint, sample."""

from __future__ import annotations

import json

import pytest
import torch
from safetensors.torch import load_file

from h2r_bench.baselines.mitty.config import MittyConfigError
from h2r_bench.baselines.mitty.weights import SHIPPED, latest_checkpoint
from h2r_bench.cli.main import main
from h2r_bench.dataset.loader import PairedClipLoader
from h2r_bench.errors import ModelError
from h2r_bench.models import ModelInput, load_model
from h2r_bench.splits import resolve_split


def small_config(tmp_path, **train):
    cfg = {"model": {"kind": "tiny", "sample_steps": 2, "guidance": 1.0,
                     "transformer": {"num_attention_heads": 2, "attention_head_dim": 12, "num_layers": 2, "ffn_dim": 32,
                                     "text_dim": 16, "freq_dim": 32},
                     "text_encoder": {"vocab_size": 64, "dim": 16, "max_length": 8}},
           "train": {"batch_size": 1, "crop": [4, 6], "codec_fit_clips": 2, "save_every_steps": 100, **train}}
    path = tmp_path / "cfg.json"
    path.write_text(json.dumps(cfg))
    return path


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """`h2r-bench train mitty --split sim-h2r/tiny --max-steps 2 --out DIR` with the default (tiny) config."""
    out = tmp_path_factory.mktemp("mitty") / "run"
    assert main(["train", "mitty", "--split", "sim-h2r/tiny", "--max-steps", "2", "--out", str(out), "--no-progress"]) == 0
    return out


def batch(mode="h2r", n=1):
    loader = PairedClipLoader(resolve_split("sim-h2r/tiny").root, batch_size=n)
    b = next(iter(loader))
    return ModelInput.from_batch(b, mode, seeds=[7] * n)


def test_train_writes_a_checkpoint_that_run_loads(trained):
    ckpt = latest_checkpoint(trained)
    assert ckpt is not None and ckpt.name == "step-0000002"
    for name in ("mitty.json", "extras.safetensors", "optimizer.pt", "transformer/config.json", "codec/config.json",
                 "text_encoder/config.json"):
        assert (ckpt / name).is_file(), name
    assert (trained / "loss.png").is_file() and (trained / "loss.jsonl").read_text().strip()
    model = load_model("mitty", weights=str(trained), steps=1)
    assert "tiny" in model.info()["weights"]
    info = model.info()["checkpoint"]
    assert info["kind"] == "tiny" and info["training"]["steps"] == 2 and info["training"]["split"] == "sim-h2r/tiny"
    assert "tiny" in info["what"] and info["parameters"]["transformer"] > 1e6
    for mode in ("h2r", "hi2r"):
        video = model.check_output(model.generate(batch(mode)), batch(mode))
        assert video.shape == (1, 41, 224, 416, 3)


def test_bad_options_are_refused(trained):
    with pytest.raises(ModelError, match="attention must be"):
        load_model("mitty", weights=str(trained), attention="causal")
    with pytest.raises(ModelError, match="steps must be"):
        load_model("mitty", weights=str(trained), steps=0)


def test_modes_differ_and_same_seed_same_video(trained):
    model = load_model("mitty", weights=str(trained), steps=2)
    h2r_a = model.generate(batch("h2r"))
    h2r_b = model.generate(batch("h2r"))
    hi2r = model.generate(batch("hi2r"))
    assert torch.equal(h2r_a, h2r_b)
    assert not torch.equal(h2r_a, hi2r)
    other = batch("h2r")
    other.seeds = [8]
    assert not torch.equal(h2r_a, model.generate(other))


def _psnr(a: torch.Tensor, b: torch.Tensor) -> float:
    mse = float(((a.double() - b.double()) / 255).square().mean())
    return 10 * torch.log10(torch.tensor(1 / max(mse, 1e-10))).item()


def test_hi2r_output_starts_with_the_given_first_frame(trained):
    """Wan 2.2 TI2V conditioning: the first latent frame is the given frame's, kept through sampling, so frame 0 is
    the codec's reconstruction of the first robot frame (h2r, which is not given it, is far from it)."""
    model = load_model("mitty", weights=str(trained), steps=2)
    hi2r, h2r = batch("hi2r"), batch("h2r")
    given = hi2r.first_robot_frame[0]
    assert _psnr(model.generate(hi2r)[0, 0], given) >= 25.0
    assert _psnr(model.generate(h2r)[0, 0], given) < _psnr(model.generate(hi2r)[0, 0], given) - 5


@pytest.mark.slow
def test_resume_continues_the_same_run(tmp_path):
    """Paused with --max-steps and resumed: the same weights as an uninterrupted run, with a decaying learning rate
    (the schedule is the config's, whatever the pause point); a resume on other data or another config is refused."""
    cfg = small_config(tmp_path, max_steps=4, decay_steps=3)
    whole, split = tmp_path / "whole", tmp_path / "split"
    args = ["train", "mitty", "--split", "sim-h2r/tiny", "--config", str(cfg), "--no-progress"]
    assert main([*args, "--out", str(whole)]) == 0
    assert main([*args, "--out", str(split), "--max-steps", "2"]) == 0
    assert main([*args, "--out", str(split), "--max-steps", "3"]) == 2  # refuses to overwrite without --resume
    assert main([*args, "--out", str(split), "--max-steps", "9", "--resume"]) == 2  # beyond the config's schedule
    assert main(["train", "mitty", "--split", "sim-epic/tiny", "--config", str(cfg), "--no-progress", "--out",
                 str(split), "--resume"]) == 2  # another split
    other = small_config(tmp_path / "o", max_steps=4, decay_steps=3, lr=1e-3) if (tmp_path / "o").mkdir() is None else None
    assert main(["train", "mitty", "--split", "sim-h2r/tiny", "--config", str(other), "--no-progress", "--out",
                 str(split), "--resume"]) == 2  # another config
    assert main([*args, "--out", str(split), "--resume"]) == 0
    a = load_file(latest_checkpoint(whole) / "transformer" / "diffusion_pytorch_model.safetensors")
    b = load_file(latest_checkpoint(split) / "transformer" / "diffusion_pytorch_model.safetensors")
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)


def test_missing_or_wrong_weights_dir_is_a_clear_error(tmp_path):
    with pytest.raises(MittyConfigError, match="no such directory"):
        load_model("mitty", weights=str(tmp_path / "nope"))
    (tmp_path / "empty").mkdir()
    with pytest.raises(MittyConfigError, match="not a Mitty weights directory"):
        load_model("mitty", weights=str(tmp_path / "empty"))
    with pytest.raises(ModelError, match="did you mean 'attention'"):
        load_model("mitty", attentio="full")


@pytest.mark.skipif(not (SHIPPED / "mitty.json").is_file(), reason="the tiny checkpoint is not shipped in this checkout")
def test_shipped_checkpoint_is_the_default():
    model = load_model("mitty", steps=1)
    info = model.info()["checkpoint"]
    assert info["source"] == "shipped tiny checkpoint" and info["training"]["split"] == "sim-h2r/train"
    assert info["path"] == "h2r_bench/baselines/mitty/weights"  # not where this copy is installed
    assert info["training"]["steps"] > 100
    size = sum(p.stat().st_size for p in SHIPPED.rglob("*") if p.is_file())
    assert size <= 50 * 2**20
