"""Graded task progress (``Task.graded``): 100 exactly when the success test passes, 0 when nothing moved, the
continuous form of each test in between, and 0 when a side condition of the test fails."""

from __future__ import annotations

import numpy as np
import pytest

from h2r_bench.envs.scene import COUNTER_TOP, CUBE_HALF, OBJECT_REST_Z, PLATE_HALF_HEIGHT
from h2r_bench.envs.tasks import SETTLE, TASKS


def _pose(x: float, y: float, z: float | None = None, name: str = "cube", tilt: float = 0.0) -> np.ndarray:
    z = COUNTER_TOP + OBJECT_REST_Z[name] if z is None else z
    return np.array([x, y, z, np.cos(tilt / 2), np.sin(tilt / 2), 0.0, 0.0])


def _start() -> dict[str, np.ndarray]:
    return {"cube": _pose(-0.10, 0.11, name="cube"), "plate": _pose(0.03, -0.11, name="plate"),
            "cup": _pose(-0.07, 0.25, name="cup"), "box": _pose(-0.14, -0.25, name="box")}


def _moved(start, **changes):
    end = {k: v.copy() for k, v in start.items()}
    end.update(changes)
    return end


@pytest.mark.parametrize("task", sorted(TASKS))
def test_nothing_moved_is_zero(task):
    start = _start()
    assert TASKS[task].graded(start, _moved(start)) == 0.0


def test_push_box_grades_forward_travel_and_zeroes_a_side_condition():
    task, start = TASKS["push_box"], _start()
    box = start["box"]
    half = _moved(start, box=_pose(box[0] + 0.045, box[1], name="box"))
    assert task.graded(start, half) == pytest.approx(100 * (0.045 - SETTLE) / (0.09 - SETTLE))
    settled = _moved(start, box=_pose(box[0] + 0.001, box[1], name="box"))  # the counter's settling, not a push
    assert task.graded(start, settled) == 0.0
    assert task.graded(start, _moved(start, box=_pose(box[0] + 0.10, box[1], name="box"))) == 100.0
    backwards = _moved(start, box=_pose(box[0] - 0.05, box[1], name="box"))
    assert task.graded(start, backwards) == 0.0
    sideways = _moved(start, box=_pose(box[0] + 0.08, box[1] + 0.05, name="box"))  # drifted 5 cm sideways
    assert task.graded(start, sideways) == 0.0
    knocked = _moved(start, box=_pose(box[0] + 0.08, box[1], name="box"), cup=_pose(0.2, 0.2, name="cup"))
    assert task.graded(start, knocked) == 0.0


def test_pull_plate_grades_travel_toward_the_person():
    task, start = TASKS["pull_plate"], _start()
    plate = start["plate"]
    assert task.graded(start, _moved(start, plate=_pose(plate[0] - 0.03, plate[1], name="plate"))) == \
        pytest.approx(100 * (0.03 - SETTLE) / (0.09 - SETTLE))
    assert task.graded(start, _moved(start, plate=_pose(plate[0] - 0.12, plate[1], name="plate"))) == 100.0
    assert task.graded(start, _moved(start, plate=_pose(plate[0] + 0.05, plate[1], name="plate"))) == 0.0


def test_grab_cup_grades_lift_and_zeroes_a_tipped_cup():
    task, start = TASKS["grab_cup"], _start()
    cup = start["cup"]
    assert task.graded(start, _moved(start, cup=_pose(cup[0], cup[1], cup[2] + 0.02, name="cup"))) == \
        pytest.approx(100 * (0.02 - SETTLE) / (0.08 - SETTLE))
    assert task.graded(start, _moved(start, cup=_pose(cup[0], cup[1], cup[2] + 0.10, name="cup"))) == 100.0
    tipped = _moved(start, cup=_pose(cup[0], cup[1], cup[2] + 0.04, name="cup", tilt=np.deg2rad(40)))
    assert task.graded(start, tipped) == 0.0


def test_pick_place_grades_the_way_to_the_plate_and_resting_on_it():
    task, start = TASKS["pick_place"], _start()
    plate = start["plate"]
    on_plate_z = plate[2] + PLATE_HALF_HEIGHT + CUBE_HALF
    placed = _moved(start, cube=_pose(plate[0] + 0.01, plate[1], on_plate_z))
    assert task.graded(start, placed) == 100.0
    held_above = _moved(start, cube=_pose(plate[0] + 0.01, plate[1], on_plate_z + 0.08))  # there, not released
    assert task.graded(start, held_above) == pytest.approx(50.0)
    cube = start["cube"]
    halfway = (cube[:2] + plate[:2]) / 2
    dropped = _moved(start, cube=_pose(halfway[0], halfway[1]))  # on the counter, half the way
    assert 0.0 < task.graded(start, dropped) < 50.0


@pytest.mark.parametrize("task", sorted(TASKS))
def test_only_success_scores_100(task):
    """Whatever the end state, graded progress is 100 exactly when the success test passes."""
    rng = np.random.default_rng(0)
    start = _start()
    for _ in range(200):
        end = {k: v.copy() for k, v in start.items()}
        name = TASKS[task].obj if task != "pull_plate" else "plate"
        end[name][:3] += rng.uniform([-0.2, -0.05, -0.01], [0.2, 0.05, 0.15])
        value = TASKS[task].graded(start, end)
        assert 0.0 <= value <= 100.0
        assert (value == 100.0) == TASKS[task].success(start, end)
