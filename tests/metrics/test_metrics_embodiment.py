"""Embodiment consistency with tiny randomly initialised models built from configs (named as such)."""

from __future__ import annotations

import importlib.machinery
import importlib.util
import json
import sys
import types
from pathlib import Path

import numpy as np
import pytest
import torch

from h2r_bench.errors import MetricUnavailableError, ScoreFileError, WeightsUnavailableError
from h2r_bench.metrics import METRICS
from h2r_bench.metrics.embodiment import (
    ARM,
    CLIP,
    CROP_SIZE,
    DEFAULT_CLIP,
    DREAMSIM,
    DREAMSIM_REQUIRED,
    HUMAN,
    EmbodimentScorer,
    embodiment_score,
    load_human_scores,
    sample_frames,
)

TEST_LABEL = "tiny-random (test)"


def _tiny_clip_dir(path: Path, full_model: bool = False) -> Path:
    """A tiny random CLIP saved with save_pretrained (vision tower, or the full CLIPModel)."""
    from transformers import CLIPConfig, CLIPImageProcessor, CLIPModel, CLIPVisionConfig, CLIPVisionModelWithProjection

    torch.manual_seed(0)
    vision = CLIPVisionConfig(hidden_size=32, intermediate_size=37, num_hidden_layers=2, num_attention_heads=4,
                              image_size=32, patch_size=8, projection_dim=16)
    if full_model:
        text = dict(hidden_size=32, intermediate_size=37, num_hidden_layers=2, num_attention_heads=4, vocab_size=99,
                    bos_token_id=0, eos_token_id=1, pad_token_id=1)
        CLIPModel(CLIPConfig(text_config=text, vision_config=vision.to_dict(), projection_dim=16)).save_pretrained(path)
    else:
        CLIPVisionModelWithProjection(vision).save_pretrained(path)
    CLIPImageProcessor(size={"shortest_edge": 32}, crop_size={"height": 32, "width": 32}).save_pretrained(path)
    (path / "h2r_weights.json").write_text(json.dumps({"label": TEST_LABEL}))
    return path


@pytest.fixture(scope="module")
def clip_dir(tmp_path_factory) -> Path:
    return _tiny_clip_dir(tmp_path_factory.mktemp("tiny-clip"))


def _clips(make_clip):
    ref = make_clip(9, 48, 80, seed=1)
    other = make_clip(9, 48, 80, seed=2)
    return ref, other


def _reference_clip_similarity(directory: Path, pred: np.ndarray, ref: np.ndarray) -> float:
    """Independent: transformers' own CLIP pipeline on the whole frames squashed to the crop size (what a split
    without masks is scored on), cosine of image embeddings, (cos + 1) / 2."""
    import cv2
    from transformers import CLIPImageProcessor, CLIPVisionModelWithProjection

    model = CLIPVisionModelWithProjection.from_pretrained(directory, local_files_only=True).eval()
    processor = CLIPImageProcessor.from_pretrained(directory, local_files_only=True)
    square = lambda v: [cv2.resize(f, (CROP_SIZE, CROP_SIZE), interpolation=cv2.INTER_AREA) for f in v]  # noqa: E731
    pred, ref = square(pred), square(ref)
    with torch.no_grad():
        a = model(**processor(images=list(pred), return_tensors="pt")).image_embeds.double()
        b = model(**processor(images=list(ref), return_tensors="pt")).image_embeds.double()
    cos = torch.nn.functional.cosine_similarity(a, b, dim=-1)
    return float(((cos + 1) / 2).mean())


def test_clip_component_with_tiny_random_weights(clip_dir: Path, tmp_path: Path, make_clip):
    scorer = EmbodimentScorer(clip_dir, tmp_path / "no-dreamsim", None)
    status = scorer.status_by_component()
    assert status[CLIP] == {"available": True, "weights": TEST_LABEL, "path": str(clip_dir)}
    assert status[DREAMSIM]["available"] is False and status[HUMAN]["available"] is False
    assert status["crops"]["weights"].startswith("whole frames")  # no split given: no masks
    ref, other = _clips(make_clip)
    same = scorer.score("clip_0", ref, ref.copy())
    assert set(same) == {ARM, CLIP} and same[CLIP] == pytest.approx(1.0, abs=1e-9) and same[ARM] == pytest.approx(1.0)
    value = scorer.score("clip_0", other, ref)[CLIP]
    idx = sample_frames(9, 8)
    assert 0.0 <= value < 1.0
    assert value == pytest.approx(_reference_clip_similarity(clip_dir, other[idx], ref[idx]), abs=1e-6)


def test_full_clip_model_directory_loads(tmp_path: Path, make_clip):
    directory = _tiny_clip_dir(tmp_path / "full", full_model=True)
    ref, other = _clips(make_clip)
    value = EmbodimentScorer(directory, tmp_path / "none", None).score("c", other, ref)[CLIP]
    assert value == pytest.approx(_reference_clip_similarity(directory, other[sample_frames(9)], ref[sample_frames(9)]),
                                  abs=1e-6)


def test_missing_weights_are_reported_not_replaced(tmp_path: Path, make_clip):
    scorer = EmbodimentScorer(tmp_path / "absent-clip", tmp_path / "absent-dreamsim", None, arm=tmp_path / "no-arm")
    status = scorer.status_by_component()
    for name in (ARM, CLIP, DREAMSIM):
        assert status[name]["available"] is False
        assert status[name]["path"].startswith(str(tmp_path))
        assert status[name]["reason"] and status[name]["how_to_fix"]
    assert "save_pretrained" in status[CLIP]["how_to_fix"] and "hf download" in status[CLIP]["how_to_fix"]
    assert scorer.available() == [] and scorer.status() == "no embodiment component available"
    ref, _ = _clips(make_clip)
    assert scorer.score("c", ref, ref) == {}
    with pytest.raises(MetricUnavailableError, match="no component"):
        embodiment_score({})
    off = EmbodimentScorer("off", "off", None).status_by_component()
    assert off[CLIP]["reason"] == off[DREAMSIM]["reason"] == "left out (off)" and off[ARM]["available"]


def test_defaults_a_hub_id_offline_and_the_dreamsim_cache_under_the_weights_root(tmp_path: Path, monkeypatch):
    """Offline (the tests' HF_HUB_OFFLINE=1) with nothing cached: CLIP's default hub id is n/a with the command
    that provides it; DreamSim's default cache is <weights root>/dreamsim; the shipped arm judge is there."""
    from huggingface_hub import constants

    monkeypatch.setenv("H2R_BENCH_WEIGHTS", str(tmp_path / "weights"))
    monkeypatch.setattr(constants, "HF_HUB_CACHE", str(tmp_path / "hf"))
    status = EmbodimentScorer().status_by_component()
    assert status[CLIP]["path"] == DEFAULT_CLIP and status[CLIP]["available"] is False
    assert "HF_HUB_OFFLINE" in status[CLIP]["reason"] and f"hf download {DEFAULT_CLIP}" in status[CLIP]["how_to_fix"]
    assert status[DREAMSIM]["path"] == str(tmp_path / "weights" / "dreamsim")
    assert status[ARM]["available"] and "shipped" in status[ARM]["weights"]
    # the shipped judge by its place in the package: a record does not say where this copy is installed
    assert status[ARM]["path"] == "h2r_bench/metrics/weights/arm-judge.safetensors"


def test_clips_reason_names_what_the_user_set_about_hf_hub_offline(tmp_path: Path, monkeypatch):
    """issue 30: the n/a reason says HF_HUB_OFFLINE=1 was set by the user, or that it was not set and the download
    failed (never blaming a setting h2r-bench made itself)."""
    import huggingface_hub
    from huggingface_hub import constants

    monkeypatch.setattr(constants, "HF_HUB_CACHE", str(tmp_path / "hf"))
    monkeypatch.setenv("HF_HUB_OFFLINE", "1")
    reason = EmbodimentScorer(dreamsim="off").status_by_component()[CLIP]["reason"]
    assert "HF_HUB_OFFLINE=1 is set in your environment" in reason and "unset it" in reason

    calls = []

    def no_network(repo, *args, local_files_only=False, **kwargs):
        calls.append(local_files_only)
        raise huggingface_hub.errors.LocalEntryNotFoundError("ConnectError: Name or service not known")

    monkeypatch.setattr(huggingface_hub, "snapshot_download", no_network)
    monkeypatch.delenv("HF_HUB_OFFLINE")
    status = EmbodimentScorer(dreamsim="off").status_by_component()[CLIP]
    assert calls == [True, False], "the cache first, then the network, since the user did not ask for offline"
    assert "could not fetch" in status["reason"] and "HF_HUB_OFFLINE is not set" in status["reason"]


def _hub_cache(root: Path, repo: str, source: Path) -> Path:
    """``source``'s files laid out as huggingface_hub's cache holds a downloaded repo (refs/main -> a snapshot)."""
    import shutil

    folder = root / ("models--" + repo.replace("/", "--"))
    snapshot = folder / "snapshots" / ("a" * 40)
    shutil.copytree(source, snapshot)
    (folder / "refs").mkdir(parents=True)
    (folder / "refs" / "main").write_text("a" * 40)
    return snapshot


def test_a_hub_id_resolves_through_the_hugging_face_cache(clip_dir: Path, tmp_path: Path, monkeypatch, make_clip):
    """The hub id a user passes (or the default) loads from the HF cache with no network: the second run of a user
    who was online once. The tiny random weights stand in for the real ones, in the cache's own layout."""
    from huggingface_hub import constants

    monkeypatch.setattr(constants, "HF_HUB_CACHE", str(tmp_path / "hf"))  # read at call time, as HF_HUB_CACHE would be
    _hub_cache(tmp_path / "hf", "someone/tiny-clip", clip_dir)
    scorer = EmbodimentScorer("someone/tiny-clip", "off", None)
    status = scorer.status_by_component()[CLIP]
    assert status["available"] and status["weights"].startswith("someone/tiny-clip (Hugging Face cache")
    ref, other = _clips(make_clip)
    value = scorer.score("c", other, ref)[CLIP]
    assert value == pytest.approx(_reference_clip_similarity(clip_dir, other[sample_frames(9)], ref[sample_frames(9)]),
                                  abs=1e-6)


def test_crops_at_the_robot_mask_see_the_arm_not_the_scene(clip_dir: Path, tmp_path: Path):
    """The mechanism behind the validity ordering, with tiny random CLIP weights and hand-made frames: a scene with a
    small "robot" patch; a generation with the same patch (a good one) and one with a different patch there (a human
    arm) look alike as whole frames, and far apart in the crops at the robot's mask."""
    rng = np.random.default_rng(0)
    # a counter's shading with some texture (uniform noise everywhere is what the arm judge learnt is no image at all)
    ramp = np.linspace(40, 180, 416)[None, None, :, None] + np.linspace(0, 40, 224)[None, :, None, None]
    scene = np.repeat(np.clip(ramp + rng.integers(-12, 13, (1, 224, 416, 3)), 0, 255).astype(np.uint8), 9, axis=0)
    masks = np.zeros((9, 224, 416), bool)
    masks[:, 90:130, 200:240] = True
    robot, human = scene.copy(), scene.copy()
    robot[:, 90:130, 200:240] = (230, 230, 235)  # a white-grey arm
    human[:, 90:130, 200:240] = (200, 140, 110)  # skin
    good = robot.copy()
    good[:, 92:132, 201:241] = robot[:, 90:130, 200:240]  # a robot drawn 2 px off
    scorer = EmbodimentScorer(clip_dir, "off", None)
    whole = {k: scorer.score("c", v, robot) for k, v in (("good", good), ("human", human))}
    crops = {k: scorer.score("c", v, robot, masks=masks) for k, v in (("good", good), ("human", human))}
    for name in (CLIP, ARM):
        assert crops["good"][name] > crops["human"][name]
        gap, whole_gap = crops["good"][name] - crops["human"][name], abs(whole["good"][name] - whole["human"][name])
        # the arm judge (trained on renders) sees two flat patches as much alike either way; the crops still widen
        # the gap (the judge on real Panda and hand crops: tests/metrics/test_arm_judge.py)
        assert gap > (2 if name == CLIP else 1.5) * whole_gap, name


def test_dreamsim_unavailable_without_the_package(tmp_path: Path, monkeypatch):
    from h2r_bench.metrics import embodiment

    monkeypatch.setattr(embodiment, "_dreamsim_installed", lambda: False)
    status = EmbodimentScorer("off", tmp_path, None).status_by_component()[DREAMSIM]
    assert status["available"] is False
    assert status["reason"] == "the dreamsim package is not installed"
    assert "pip install 'h2r-bench[embodiment]'" in status["how_to_fix"]


class _TinyPerceptual(torch.nn.Module):
    """Stands in for DreamSim's PerceptualModel: 1 - cosine of a random linear embedding."""

    def __init__(self):
        super().__init__()
        torch.manual_seed(0)
        self.embed = torch.nn.Linear(3 * 16 * 16, 8)

    def forward(self, a, b):
        ea, eb = self.embed(a.flatten(1)), self.embed(b.flatten(1))
        return 1 - torch.nn.functional.cosine_similarity(ea, eb, dim=-1)


@pytest.fixture
def fake_dreamsim(monkeypatch):
    """A stand-in `dreamsim` package (the real one is not installed here): same `dreamsim()` signature."""
    calls = []
    module = types.ModuleType("dreamsim")
    module.__spec__ = importlib.machinery.ModuleSpec("dreamsim", None)

    def dreamsim(pretrained=True, device="cuda", cache_dir="./models", normalize_embeds=True, dreamsim_type="ensemble"):
        calls.append((pretrained, device, cache_dir, dreamsim_type))
        if (Path(cache_dir) / "trigger-download").exists():  # what the real one does when a file is missing
            torch.hub.download_url_to_file("https://example.invalid/weights.zip", str(Path(cache_dir) / "w.zip"))

        def preprocess(image):
            x = torch.from_numpy(np.array(image.resize((16, 16)))).permute(2, 0, 1).float() / 255
            return x[None]

        return _TinyPerceptual().eval(), preprocess

    module.dreamsim = dreamsim
    monkeypatch.setitem(sys.modules, "dreamsim", module)
    return calls


def _dreamsim_cache(path: Path, dreamsim_type: str = "ensemble") -> Path:
    for rel in DREAMSIM_REQUIRED[dreamsim_type]:
        (path / rel).parent.mkdir(parents=True, exist_ok=True)
        (path / rel).write_bytes(b"")
    (path / "h2r_weights.json").write_text(json.dumps({"label": TEST_LABEL}))
    return path


def test_dreamsim_component_glue(tmp_path: Path, fake_dreamsim, make_clip):
    empty = EmbodimentScorer(tmp_path / "clip", tmp_path / "empty", None).status_by_component()[DREAMSIM]
    assert empty["available"] is False and "no such directory" in empty["reason"]
    partial = tmp_path / "partial"
    (partial / "ensemble_lora").mkdir(parents=True)
    status = EmbodimentScorer(None, partial, None).status_by_component()[DREAMSIM]
    assert status["available"] is False and "dino_vitb16_pretrain.pth" in status["reason"]

    cache = _dreamsim_cache(tmp_path / "dreamsim")
    scorer = EmbodimentScorer("off", cache, None, arm=tmp_path / "no-arm")
    assert scorer.status_by_component()[DREAMSIM] == {"available": True, "weights": f"{TEST_LABEL} (ensemble)", "path": str(cache)}
    ref, other = _clips(make_clip)
    assert scorer.score("c", ref, ref) == {DREAMSIM: pytest.approx(1.0, abs=1e-6)}
    value = scorer.score("c", other, ref)[DREAMSIM]
    assert 0.0 <= value <= 1.0
    assert fake_dreamsim == [(True, "cpu", str(cache), "ensemble")]

    (cache / "trigger-download").touch()
    with pytest.raises(WeightsUnavailableError, match="tried to download"):
        EmbodimentScorer("off", cache, None).score("c", ref, ref)


def test_dreamsim_fetches_its_weights_through_its_own_loader_when_online(tmp_path: Path, fake_dreamsim, monkeypatch):
    """Without HF_HUB_OFFLINE the package's own loader is asked to fill its cache directory (the stand-in writes
    the files the real one downloads); with it, nothing is fetched and the reason says so."""
    def fetching(pretrained=True, device="cuda", cache_dir="./models", normalize_embeds=True, dreamsim_type="ensemble"):
        fake_dreamsim.append(("fetch", cache_dir))
        _dreamsim_cache(Path(cache_dir), dreamsim_type)
        return _TinyPerceptual().eval(), lambda image: torch.zeros(1, 3, 16, 16)

    monkeypatch.setattr(sys.modules["dreamsim"], "dreamsim", fetching)
    offline = EmbodimentScorer("off", tmp_path / "ds", None).status_by_component()[DREAMSIM]
    assert not offline["available"] and "HF_HUB_OFFLINE=1 is set in your environment" in offline["reason"]
    assert fake_dreamsim == []
    monkeypatch.delenv("HF_HUB_OFFLINE")
    online = EmbodimentScorer("off", tmp_path / "ds", None).status_by_component()[DREAMSIM]
    assert online["available"] and fake_dreamsim == [("fetch", str(tmp_path / "ds"))]


def test_human_scores_from_csv_and_json(tmp_path: Path, make_clip):
    csv_file = tmp_path / "scores.csv"
    csv_file.write_text("clip_id,score,rater\nc0,0.75,a\nc1,1,b\n")
    json_file = tmp_path / "scores.json"
    json_file.write_text(json.dumps({"c0": 0.75, "c1": 1.0}))
    assert load_human_scores(csv_file) == load_human_scores(json_file) == {"c0": 0.75, "c1": 1.0}
    scorer = EmbodimentScorer("off", "off", csv_file, arm=tmp_path / "no-arm")
    assert scorer.status_by_component()[HUMAN] == {"available": True, "weights": "2 clips rated", "path": str(csv_file)}
    ref, _ = _clips(make_clip)
    assert scorer.score("c0", ref, ref) == {HUMAN: 0.75}
    with pytest.raises(ScoreFileError, match="no score for clip 'c9'"):
        scorer.score("c9", ref, ref)


@pytest.mark.parametrize(
    ("name", "content", "match"),
    [("s.csv", "clip_id,score\nc0,1.5\n", "outside"), ("s.csv", "id,value\nc0,1\n", "header"),
     ("s.csv", "clip_id,score\nc0,0.5\nc0,0.6\n", "twice"), ("s.json", "[1, 2]", "JSON object"),
     ("s.json", '{"c0": "x"}', "not a number"), ("s.txt", "", "suffix")],
)
def test_malformed_human_score_files(tmp_path: Path, name, content, match):
    path = tmp_path / name
    path.write_text(content)
    with pytest.raises(ScoreFileError, match=match):
        load_human_scores(path)


def test_embodiment_score_combines_components():
    score = embodiment_score({HUMAN: 0.5, CLIP: 0.9, DREAMSIM: 0.7})
    assert score.value == pytest.approx(70.0)
    assert score.components == (CLIP, DREAMSIM, HUMAN)
    assert score.to_dict() == {"embodiment": pytest.approx(70.0), "components": [CLIP, DREAMSIM, HUMAN]}
    assert embodiment_score({CLIP: 0.8}).to_dict()["components"] == [CLIP]
    with pytest.raises(ValueError, match="outside"):
        embodiment_score({CLIP: 1.2})
    with pytest.raises(ValueError, match="unknown"):
        embodiment_score({"lpips": 0.3})
    lo, hi = METRICS["embodiment"].lower, METRICS["embodiment"].upper
    assert lo <= score.value <= hi


def test_frames_are_sampled_evenly():
    assert sample_frames(41, 8).tolist() == [0, 6, 11, 17, 23, 29, 34, 40]
    assert sample_frames(5, 8).tolist() == [0, 1, 2, 3, 4]
    assert sample_frames(41, None).tolist() == list(range(41))
