"""Split registry, catalog pools and placement: no rendering, fast."""

from __future__ import annotations

import numpy as np
import pytest

from h2r_bench.dataset.record import check_clip_id
from h2r_bench.envs import SIM_SPLITS, TASK_NAMES, clip_recipe, get_split
from h2r_bench.envs.catalog import KITCHENS, LAYOUTS, TEXTURE_SETS, UNSEEN_KITCHENS
from h2r_bench.envs.hand import FINGERTIPS, KEYPOINT_NAMES
from h2r_bench.envs.tasks import FOOTPRINT, TASKS, initial_poses
from h2r_bench.errors import SplitNotFoundError

EXPECTED = {"sim-h2r/train", "sim-h2r/test", "sim-h2r/tiny", "sim-epic/train", "sim-epic/seen", "sim-epic/unseen", "sim-epic/tiny"}


def test_split_registry():
    assert set(SIM_SPLITS) == EXPECTED
    for name, spec in SIM_SPLITS.items():
        assert spec.name == name
        assert spec.camera == ("fixed" if name.startswith("sim-h2r") else "egocentric")
        assert spec.description and spec.num_clips > 0
        check_clip_id(f"{spec.id_prefix}-000123")
    assert SIM_SPLITS["sim-h2r/tiny"].num_clips == 4 and SIM_SPLITS["sim-epic/tiny"].num_clips == 4
    assert SIM_SPLITS["sim-epic/seen"].seen is True and SIM_SPLITS["sim-epic/unseen"].seen is False
    assert SIM_SPLITS["sim-h2r/test"].seen is None
    with pytest.raises(SplitNotFoundError, match="Did you mean sim-h2r/test"):
        get_split("sim-h2r/tset")


def _surface_keys(texture_ids):
    return {s.key for t in texture_ids for s in TEXTURE_SETS[t].surfaces()}


def test_unseen_kitchens_never_in_train():
    unseen = SIM_SPLITS["sim-epic/unseen"]
    assert set(unseen.kitchens) == set(UNSEEN_KITCHENS)
    for spec in SIM_SPLITS.values():
        if not spec.is_train:
            continue
        assert not set(spec.kitchens) & set(unseen.kitchens), spec.name
        assert not set(spec.layouts) & set(unseen.layouts), spec.name
        assert not set(spec.textures) & set(unseen.textures), spec.name
        # not even one texture image or procedural colour is shared
        assert not _surface_keys(spec.textures) & _surface_keys(unseen.textures), spec.name
    # and the clips actually drawn for train splits use only their pools
    for index in range(40):
        recipe = clip_recipe("sim-epic/train", index)
        assert recipe.kitchen not in unseen.kitchens
        assert KITCHENS[recipe.kitchen].layout not in unseen.layouts


def test_recipes_are_deterministic_and_cover_tasks():
    assert clip_recipe("sim-h2r/test", 7) == clip_recipe("sim-h2r/test", 7)
    assert clip_recipe("sim-h2r/test", 7) != clip_recipe("sim-h2r/test", 7, attempt=1)
    assert clip_recipe("sim-h2r/test", 7, seed=5) != clip_recipe("sim-h2r/test", 7)
    for split in ("sim-h2r/tiny", "sim-epic/tiny"):
        tasks = {clip_recipe(split, i).task for i in range(SIM_SPLITS[split].num_clips)}
        assert tasks == set(TASK_NAMES) == {"pick_place", "grab_cup", "push_box", "pull_plate"}


def test_task_texts():
    assert TASKS["pick_place"].text == "pick up the cube and place it on the plate"
    assert TASKS["grab_cup"].text == "grab the cup"
    assert TASKS["push_box"].text == "push the box forward"
    assert TASKS["pull_plate"].text == "pull the plate toward you"


@pytest.mark.parametrize("task", sorted(TASKS))
def test_placements_do_not_overlap(task):
    for layout in LAYOUTS.values():
        for seed in range(5):
            poses = initial_poses(TASKS[task], np.random.default_rng(seed), layout)
            names = list(poses)
            for i, a in enumerate(names):
                for b in names[i + 1 :]:
                    gap = np.hypot(*(poses[a][:2] - poses[b][:2]))
                    assert gap > FOOTPRINT[a] + FOOTPRINT[b], (task, layout.id, a, b)


def test_keypoint_order_is_mediapipe():
    assert len(KEYPOINT_NAMES) == 21
    assert KEYPOINT_NAMES[0] == "wrist"
    assert FINGERTIPS == (4, 8, 12, 16, 20)
    for i, finger in zip(FINGERTIPS, ("thumb", "index", "middle", "ring", "pinky"), strict=True):
        assert KEYPOINT_NAMES[i] == f"{finger}_tip"
        assert all(KEYPOINT_NAMES[j].startswith(finger) for j in range(i - 3, i + 1))


def test_the_robot_base_stands_on_the_counter_and_has_one_home():
    """envs.scene.ROBOT_BASE is the calibration module's SIM_ROBOT_BASE (what every sim clip's calibration publishes)."""
    from h2r_bench.calibration import SIM_ROBOT_BASE
    from h2r_bench.envs.scene import COUNTER_TOP, ROBOT_BASE

    assert ROBOT_BASE is SIM_ROBOT_BASE and ROBOT_BASE[2] == COUNTER_TOP and ROBOT_BASE[0] < 0
