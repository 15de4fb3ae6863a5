"""`data convert folders` pairs by stem and names every problem before it encodes anything."""

from __future__ import annotations

import numpy as np
import pytest

from h2r_bench.convert.folders import plan_pairs
from h2r_bench.errors import SourceError
from h2r_bench.video import write_video


def _videos(folder, *names):
    folder.mkdir(parents=True, exist_ok=True)
    for name in names:
        write_video(folder / name, np.zeros((2, 16, 16, 3), np.uint8), fps=8)


def test_pairs_by_stem_and_lists_the_unmatched(tmp_path):
    _videos(tmp_path / "human", "a.mp4", "b.mp4")
    _videos(tmp_path / "robot", "b.mp4", "c.mp4")
    with pytest.raises(SourceError) as err:
        plan_pairs(tmp_path / "human", tmp_path / "robot")
    text = str(err.value)
    assert "human/a.mp4: no robot video with the stem 'a'" in text
    assert "robot/c.mp4: no human video with the stem 'c'" in text


def test_colliding_ids_bad_names_and_captions_are_named_up_front(tmp_path):
    _videos(tmp_path / "human", "x y.mp4", "x-y.mp4", f"{'z' * 140}.mp4", "ok.mp4")
    _videos(tmp_path / "robot", "x y.mp4", "x-y.mp4", f"{'z' * 140}.mp4", "ok.mp4")
    (tmp_path / "robot" / "ok.txt").write_bytes("café".encode("latin-1"))
    with pytest.raises(SourceError) as err:
        plan_pairs(tmp_path / "human", tmp_path / "robot", prefix="p")
    text = str(err.value)
    assert "both give the clip id 'p-x-y'" in text
    assert "is not allowed" in text and "zzzz" in text
    assert "ok.txt: not UTF-8" in text


def test_matching_folders_pair(tmp_path):
    _videos(tmp_path / "human", "b.mp4", "a.mov")
    _videos(tmp_path / "robot", "a.mp4", "b.mp4")
    (tmp_path / "robot" / "a.txt").write_text("pick the cup", encoding="utf-8")
    pairs = plan_pairs(tmp_path / "human", tmp_path / "robot", prefix="p")
    assert [(p.clip_id, p.human.name, p.robot.name, p.task) for p in pairs] == [
        ("p-a", "a.mov", "a.mp4", "pick the cup"), ("p-b", "b.mp4", "b.mp4", None)]
