import json

import pytest

from h2r_bench.envs import SIM_SPLITS
from h2r_bench.errors import SplitNotFoundError
from h2r_bench.leaderboard.manifests import known_manifests
from h2r_bench.splits import SPLITS, TASKS, resolve_split, split_status


def test_registry_covers_tasks_and_splits():
    assert set(TASKS) == {"h2r", "epic", "sim-h2r", "sim-epic"}
    assert {"h2r/train", "h2r/test", "epic/seen", "epic/unseen", "sim-h2r/tiny", "sim-epic/tiny"} <= set(SPLITS)
    for name, sim in SIM_SPLITS.items():
        assert SPLITS[name].expected_clips == sim.num_clips


@pytest.mark.parametrize("name", ["sim-h2r/tiny", "sim-epic/tiny"])
def test_shipped_tiny_splits_match_their_manifest_and_the_board(name):
    split = resolve_split(name)
    split.verify()  # sha256 of every video file
    assert len(split.clip_ids) == 4
    known = known_manifests()
    assert known[split.manifest_hash]["split"] == name and known[split.manifest_hash]["clip_ids"] == split.clip_ids


def test_missing_split_says_where_and_how(tmp_path, monkeypatch):
    monkeypatch.setenv("H2R_BENCH_DATA", str(tmp_path))
    with pytest.raises(SplitNotFoundError) as err:
        resolve_split("sim-epic/unseen")
    assert str(tmp_path / "sim-epic" / "unseen") in str(err.value)
    assert "h2r-bench data build-sim --split sim-epic/unseen" in str(err.value)
    with pytest.raises(SplitNotFoundError, match=r"h2r-bench data convert h2r --src"):
        resolve_split("h2r/test")
    rows = {r["split"]: r for r in split_status()}
    assert rows["sim-h2r/tiny"]["present"] and not rows["h2r/test"]["present"]


def test_unknown_split_suggests():
    with pytest.raises(SplitNotFoundError, match="Did you mean sim-epic/unseen"):
        resolve_split("sim-epic/unsen")


def test_tampered_manifest_is_detected(tmp_path):
    import shutil

    root = shutil.copytree(resolve_split("sim-h2r/tiny").root, tmp_path / "copy")
    path = root / "h2r_bench" / "manifest.json"
    manifest = json.loads(path.read_text())
    manifest["clips"][0]["clip_id"] = "other"
    path.write_text(json.dumps(manifest))
    with pytest.raises(Exception, match="does not match its contents"):
        resolve_split(root).manifest
