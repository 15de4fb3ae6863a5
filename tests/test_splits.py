import json

import pytest

from h2r_bench.envs import SIM_SPLITS
from h2r_bench.errors import SplitNotFoundError
from h2r_bench.leaderboard.manifests import known_manifests
from h2r_bench.splits import PACKAGE_DATA, SHIPPED, SPLITS, TASKS, resolve_split, split_status


def test_registry_covers_tasks_and_splits():
    assert set(TASKS) == {"h2r", "epic", "sim-h2r", "sim-epic"}
    assert {"h2r/train", "h2r/test", "epic/seen", "epic/unseen", "sim-h2r/tiny", "sim-epic/tiny"} <= set(SPLITS)
    for name, sim in SIM_SPLITS.items():
        assert SPLITS[name].expected_clips == sim.num_clips


@pytest.mark.parametrize("name", sorted(SHIPPED))
def test_shipped_splits_match_their_manifest_and_the_board(name):
    """The board's sim splits ship with the package (a rendering on another machine is another split version)."""
    split = resolve_split(name)
    assert split.root.is_relative_to(PACKAGE_DATA)
    split.verify()  # sha256 of every video file
    assert len(split.clip_ids) == SPLITS[name].expected_clips
    known = known_manifests()
    assert known[split.manifest_hash]["split"] == name and known[split.manifest_hash]["clip_ids"] == split.clip_ids


def test_missing_split_says_where_and_how(tmp_path, monkeypatch):
    monkeypatch.setenv("H2R_BENCH_DATA", str(tmp_path))
    with pytest.raises(SplitNotFoundError) as err:
        resolve_split("sim-epic/train")
    assert str(tmp_path / "sim-epic" / "train") in str(err.value)
    assert "h2r-bench data build-sim --split sim-epic/train" in str(err.value)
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


def _readme_snippet() -> str:
    """The README's LeRobotDataset snippet, as a user copies it."""
    import re
    from pathlib import Path

    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text(encoding="utf-8")
    (block,) = [b for b in re.findall(r"```python\n(.*?)```", readme, re.S) if "LeRobotDataset(" in b]
    return block


def test_the_readmes_lerobot_snippet_works_from_any_folder_and_without_the_hub(tmp_path):
    """issue 30: the snippet used a relative root: from another folder lerobot created ./h2r_bench/data/sim-h2r/tiny
    (an empty folder that then shadows the package) and asked the Hub for it. Now: an absolute root, read locally
    with HF_HUB_OFFLINE unset and the Hub unreachable, and nothing written into the current folder."""
    import os
    import subprocess
    import sys

    code = _readme_snippet() + (
        "\nfrom h2r_bench.dataset.loader import PairedClipLoader\n"  # the loader opens LeRobot's metadata too
        "batch = next(iter(PairedClipLoader('sim-h2r/tiny', batch_size=1, with_labels=True)))\n"
        "print(len(ds), tuple(ds[0]['observation.images.robot'].shape), split.root.is_absolute())\n")
    env = {k: v for k, v in os.environ.items() if k != "HF_HUB_OFFLINE"}
    env["HF_ENDPOINT"] = "http://127.0.0.1:9"  # a closed port: any Hub request fails
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path, env=env,
                          timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    assert done.stdout.strip().splitlines()[-1] == "164 (3, 224, 416) True", done.stdout  # 4 clips x 41 frames
    assert list(tmp_path.iterdir()) == [], "the snippet wrote into the current folder"


def test_a_missing_split_or_relative_root_is_refused_before_anything_is_created(tmp_path, monkeypatch):
    """A split that is not present fails in resolve_split, naming how to build it, so the snippet never reaches
    lerobot (which would create the folder); the old relative root from another folder is refused too."""
    from h2r_bench.dataset.loader import PairedClipDataset
    from h2r_bench.errors import DatasetError

    data = tmp_path / "data"
    monkeypatch.setenv("H2R_BENCH_DATA", str(data))
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SplitNotFoundError, match="build-sim --split sim-h2r/train"):
        resolve_split("sim-h2r/train")
    with pytest.raises(DatasetError, match="no such folder"):
        resolve_split("h2r_bench/data/sim-h2r/tiny")
    with pytest.raises(DatasetError, match="no such folder"):
        PairedClipDataset("h2r_bench/data/sim-h2r/tiny")
    assert list(tmp_path.iterdir()) == []
