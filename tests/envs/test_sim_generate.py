"""generate_clips' bookkeeping (retries, counters, ids) with the simulator stubbed out."""

from __future__ import annotations

from types import SimpleNamespace

import pytest

from h2r_bench.envs import GenerationStats, generate_clips


@pytest.fixture
def stub(monkeypatch):
    """simulate() fails on attempt 0 of odd clips and always for clip 2; make_clip returns a stub."""
    from h2r_bench.envs import paired, splits

    calls = []

    def simulate(recipe):
        index, attempt = calls_index[recipe.seed]
        calls.append((index, attempt))
        ok = index != 2 and not (index % 2 == 1 and attempt == 0)
        return SimpleNamespace(success=ok, recipe=recipe)

    calls_index = {}
    real_recipe = splits.clip_recipe

    def clip_recipe(spec, index, seed=None, attempt=0):
        recipe = real_recipe(spec, index, seed, attempt)
        calls_index[recipe.seed] = (index, attempt)
        return recipe

    monkeypatch.setattr(paired, "simulate", simulate)
    monkeypatch.setattr(splits, "clip_recipe", clip_recipe)
    monkeypatch.setattr(paired, "make_clip", lambda clip_id, recipe, meta, sim: SimpleNamespace(clip_id=clip_id, meta=meta))
    return calls


def test_retries_and_counts(stub):
    seen = []
    stats = GenerationStats()
    clips = list(generate_clips("sim-h2r/test", 4, on_attempt=seen.append, max_attempts=3, stats=stats))
    assert [c.clip_id for c in clips] == ["sim-h2r-test-000000", "sim-h2r-test-000001", "sim-h2r-test-000003"]
    assert [c.meta["attempts"] for c in clips] == [1, 2, 2]
    assert stats.kept == 3 and stats.dropped_clips == 1 and stats.failed_attempts == 1 + 3 + 1
    assert seen.count(True) == 3 and seen.count(False) == 5
    assert all(c.meta["split"] == "sim-h2r/test" and c.meta["seen"] is None for c in clips)


def test_bad_arguments():
    with pytest.raises(ValueError, match="num_clips"):
        list(generate_clips("sim-h2r/test", -1))
