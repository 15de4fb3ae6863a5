"""A sim clip through the lead's LeRobot writer: it opens with LeRobotDataset, extras round-trip."""

from __future__ import annotations

import numpy as np


def test_written_clip_opens_with_lerobot(tmp_path, fixed_clip):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from h2r_bench.dataset import layout
    from h2r_bench.dataset.writer import write_paired_dataset

    root = write_paired_dataset(tmp_path / "sim", [fixed_clip], "h2r-bench/sim-h2r-tiny", split="sim-h2r/tiny", source="sim", progress=False)
    ds = LeRobotDataset("h2r-bench/sim-h2r-tiny", root=root)
    assert ds.num_episodes == 1 and ds.num_frames == 41
    item = ds[20]
    assert tuple(item[layout.HUMAN_KEY].shape) == (3, 224, 416)
    assert tuple(item[layout.ROBOT_KEY].shape) == (3, 224, 416)
    assert np.allclose(item[layout.STATE_KEY].numpy(), fixed_clip.state[20], atol=1e-6)
    assert np.allclose(item[layout.KEYPOINTS_KEY].numpy(), fixed_clip.hand_keypoints[20], atol=1e-6)
    assert item["task"] == fixed_clip.task
    # the decoded video is close to the rendered frames (lossy codec)
    decoded = (item[layout.ROBOT_KEY].numpy().transpose(1, 2, 0) * 255).round()
    assert np.abs(decoded - fixed_clip.robot[20]).mean() < 12
    extras = layout.load_extras(root, fixed_clip.clip_id)
    assert np.array_equal(extras["human_mask"], fixed_clip.extras["human_mask"])
    assert np.array_equal(extras["robot_mask"], fixed_clip.extras["robot_mask"])
    assert extras["hand_keypoints_2d"].shape == (41, 21, 2)
