"""The evaluator with embodiment components present (tiny random CLIP, a human score file) and its cache."""

from __future__ import annotations

import json

import numpy as np
import pytest

from h2r_bench.dataset.loader import PairedClipDataset
from h2r_bench.evaluate import EvalConfig, evaluate
from h2r_bench.leaderboard import make_submission
from h2r_bench.leaderboard.validate import check_submission
from h2r_bench.predictions import write_prediction
from h2r_bench.splits import resolve_split


@pytest.fixture(scope="module")
def tiny_clip_dir(tmp_path_factory):
    """A randomly initialised two-layer CLIP vision tower saved like a real checkpoint (not CLIP's weights)."""
    import torch
    from transformers import CLIPImageProcessor, CLIPVisionConfig, CLIPVisionModelWithProjection

    path = tmp_path_factory.mktemp("clip")
    torch.manual_seed(0)
    config = CLIPVisionConfig(hidden_size=32, intermediate_size=37, num_hidden_layers=2, num_attention_heads=4,
                              image_size=32, patch_size=8, projection_dim=16)
    CLIPVisionModelWithProjection(config).save_pretrained(path)
    CLIPImageProcessor(size={"shortest_edge": 32}, crop_size={"height": 32, "width": 32}).save_pretrained(path)
    (path / "h2r_weights.json").write_text(json.dumps({"label": "tiny-random (test)"}))
    return path


def test_embodiment_components_and_feature_cache(tmp_path, tiny_clip_dir):
    split = resolve_split("sim-epic/tiny")
    ids = split.clip_ids[:2]
    dataset = PairedClipDataset(split.root)
    for clip_id in ids:
        write_prediction(tmp_path / "pred", clip_id, dataset.clip(clip_id).human)
    scores = tmp_path / "scores.csv"
    scores.write_text("clip_id,score\n" + "".join(f"{c},{0.25 * (i + 1)}\n" for i, c in enumerate(ids)))
    config = EvalConfig(clip_weights=tiny_clip_dir, human_scores=scores, cache_dir=tmp_path / "cache", progress=False)

    result = evaluate(tmp_path / "pred", split, config=config, clip_ids=ids)

    emb = result["aggregates"]["embodiment"]
    assert emb["components"] == ["arm_similarity", "clip_similarity", "human_score"]
    assert "dreamsim" in emb["unavailable"]["dreamsim_similarity"]
    assert result["embodiment_status"]["clip_similarity"]["weights"] == "tiny-random (test)"
    assert result["embodiment_status"]["crops"]["weights"] == "reference robot mask boxes"
    for i, row in enumerate(result["per_clip"]):
        assert 0 <= row["clip_similarity"] <= 1 and row["human_score"] == 0.25 * (i + 1)
        parts = [row["arm_similarity"], row["clip_similarity"], row["human_score"]]
        assert row["embodiment"] == pytest.approx(100 * np.mean(parts))
    assert emb["value"] == pytest.approx(np.mean([r["embodiment"] for r in result["per_clip"]]))
    from h2r_bench.metrics.feature_cache import I3D_FEATURE_VERSION
    from h2r_bench.metrics.motion import FLOW_VERSION
    from h2r_bench.scoring import GENERATED

    for version in (I3D_FEATURE_VERSION, FLOW_VERSION):  # the references' I3D features and flows, reused next time
        cached = [p for p in (tmp_path / "cache" / version).rglob("*.npy") if GENERATED not in p.parts]
        assert sorted(p.stem for p in cached) == sorted(ids), version

    from h2r_bench.leaderboard.features import encode_features

    manifests = {split.manifest_hash: {"split": split.name, "clip_ids": ids,
                                       "features": encode_features(result["_features"]["reference"])}}
    method = {"name": "unit", "description": "", "url": None, "authors": None, "baseline": False}
    problems = check_submission(make_submission(result, method), manifests)
    # human scores come only from an expert study's scores file: a submission carrying them is refused
    assert problems and all("no study scores file is attached" in p for p in problems), problems

    again = evaluate(tmp_path / "pred", split, config=config, clip_ids=ids)
    assert again["per_clip"] == result["per_clip"] and again["aggregates"] == result["aggregates"]
