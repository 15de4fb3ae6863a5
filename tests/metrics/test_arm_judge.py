"""h2r-bench's arm-appearance judge: the shipped weights load fast and score the right way round; its training is
reproducible from a seed; a bad weights file is a clear error; crops follow the mask."""

from __future__ import annotations

import time

import numpy as np
import pytest

from h2r_bench.errors import H2RError
from h2r_bench.metrics import arm_judge


def test_shipped_weights_load_fast_and_are_small():
    import torch  # noqa: F401  (imported by everything that scores; not part of the judge's own load)

    assert arm_judge.WEIGHTS.stat().st_size <= 10 * 2**20
    t0 = time.perf_counter()
    net = arm_judge.load()
    assert time.perf_counter() - t0 < 1.0
    record = net.training_record
    assert record["command"].startswith("OMP_NUM_THREADS=1 python -m h2r_bench.metrics.train_arm_judge")
    assert record["splits"] == ["sim-h2r/train", "sim-epic/train"]
    held = record["held_out"]
    assert held["robot_4_frames_later"] > 0.95 and held["scene_without_robot"] < 0.75 and held["human_hand"] < 0.75
    assert max(held["black_crop"], held["grey_crop"], held["noise_crop"]) < held["human_hand"]


def test_the_panda_scores_above_the_human_arm_and_the_empty_scene():
    """On a sim-h2r/tiny clip: its robot crops against themselves, against the human video's crops at the same
    boxes (copy-human) and against a still first frame."""
    from h2r_bench.dataset.layout import load_extras
    from h2r_bench.dataset.loader import PairedClipDataset
    from h2r_bench.splits import resolve_split

    split = resolve_split("sim-h2r/tiny")
    cid = split.clip_ids[0]
    clip = PairedClipDataset(split.root).clip(cid)
    masks = load_extras(split.root, cid, keys=("robot_mask",))["robot_mask"]
    frames = np.arange(0, 41, 5)
    net = arm_judge.load()

    def score(video):
        a, b = arm_judge.embodiment_crops(video, clip.robot, masks, frames, net.config.size)
        return arm_judge.similarity(net, a, b)

    assert score(clip.robot) == pytest.approx(1.0)
    assert score(clip.human) < 0.8
    assert score(clip.robot[::-1].copy()) > score(clip.human)  # a robot in the wrong place still looks like one
    # a video with no image at all is further from the robot than the human arm is (issue 28: they scored above)
    from h2r_bench.probes import alter

    for probe in ("black", "grey", "noise", "flashing"):
        assert score(alter(clip.robot, probe, seed=1)) < score(clip.human), probe


def test_the_mask_free_region_is_where_robot_and_human_videos_differ():
    """A real-format split has no masks: the embodiment box comes from where the pair's two videos differ."""
    rng = np.random.default_rng(0)
    ramp = np.linspace(20, 160, 416)[None, None, :, None]  # a counter's shading, no colour near the embodiments'
    scene = np.broadcast_to(ramp + rng.integers(0, 20, (2, 224, 1, 3)), (2, 224, 416, 3)).astype(np.uint8)
    human, robot = scene.copy(), scene.copy()
    human[:, 120:180, 40:90] = (230, 180, 150)  # the hand and forearm
    robot[:, 100:170, 200:250] = (250, 250, 250)  # the robot
    codec = rng.integers(-6, 7, scene.shape)  # small differences such as a lossy codec leaves everywhere
    human = np.clip(human.astype(int) + codec, 0, 255).astype(np.uint8)
    masks = arm_judge.difference_masks(robot, human)
    assert masks[:, 100:170, 200:250].all() and masks[:, 120:180, 40:90].all()
    outside = np.ones(masks.shape[1:], bool)
    outside[100:170, 200:250] = outside[120:180, 40:90] = False
    assert not masks[:, outside].any()
    x0, y0, x1, y1 = arm_judge.mask_box(masks[0])
    assert x0 <= 40 and x1 >= 250 and y0 <= 100 and y1 >= 180  # the box holds both embodiments
    assert not arm_judge.difference_masks(robot, robot).any()  # nothing differs: no box (whole frames)


def test_crops_follow_the_mask_and_fall_back_to_whole_frames():
    mask = np.zeros((224, 416), bool)
    mask[50:70, 100:140] = True
    x0, y0, x1, y1 = arm_judge.mask_box(mask)
    assert x1 - x0 == y1 - y0 and x0 <= 100 and x1 >= 140 and y0 <= 50 and y1 >= 70  # square, holds the mask
    assert arm_judge.mask_box(np.zeros((224, 416), bool)) is None
    video = np.zeros((3, 224, 416, 3), np.uint8)
    masks = np.zeros((3, 224, 416), bool)
    a, _ = arm_judge.embodiment_crops(video, video, masks, np.arange(3), 32)
    assert a.shape == (3, 32, 32, 3)  # every mask empty: whole frames


def test_training_is_reproducible_from_a_seed(tmp_path):
    from safetensors.torch import load_file

    from h2r_bench.metrics.train_arm_judge import train

    paths = [train(tmp_path / f"{i}.safetensors", steps=3, batch=12, val_clips=1, eval_every=3, limit=2,
                   splits=("sim-h2r/tiny",), progress=False) for i in range(2)]
    a, b = (load_file(p) for p in paths)
    assert a.keys() == b.keys() and all(np.array_equal(a[k].numpy(), b[k].numpy()) for k in a)


def test_a_bad_weights_file_is_a_clear_error(tmp_path):
    from safetensors.torch import save_file
    import torch

    garbage = tmp_path / "garbage.safetensors"
    garbage.write_bytes(b"not a safetensors file")
    with pytest.raises(H2RError, match="not a safetensors file"):
        arm_judge.load(garbage)
    foreign = tmp_path / "foreign.safetensors"
    save_file({"w": torch.zeros(2)}, str(foreign), metadata={"format": "something-else"})
    with pytest.raises(H2RError, match="not an arm-judge weights file"):
        arm_judge.load(foreign)
    with pytest.raises(H2RError, match="Train it"):
        arm_judge.load(tmp_path / "missing.safetensors")
