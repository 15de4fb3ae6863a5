"""The rule's counted clips (``h2r_bench.leaderboard.counting``): a clip whose video shows no robot, or not the clip's
scene, counts at its key's worst value, so no such video can outrank a real method through its rollouts."""

from __future__ import annotations

import pytest

from h2r_bench.leaderboard.counting import ROBOT_FRAMES, SCENE_PSNR_DB, counted_values, failed_gate
from h2r_bench.leaderboard.table import COLUMNS, SIM_RULE, Cell, Entry, entry_from_submission, rank_entries

FRAMES = 41
ROBOT = {"psnr": SCENE_PSNR_DB + 6.0, "no_robot_frames": 0.0}  # a robot in the clip's scene


@pytest.mark.parametrize(("row", "why"), [
    (ROBOT, None),
    ({**ROBOT, "psnr": SCENE_PSNR_DB - 0.1}, "scene"),  # another clip's scene
    ({**ROBOT, "psnr": float("nan")}, "scene"),
    ({**ROBOT, "no_robot_frames": FRAMES - ROBOT_FRAMES * FRAMES + 1}, "robot"),  # a gripper in fewer than half
    ({**ROBOT, "no_robot_frames": float(int((1 - ROBOT_FRAMES) * FRAMES))}, None),  # in at least half
    ({"psnr": SCENE_PSNR_DB + 1.0}, None),  # a split without the pose estimator: only the scene gate
    ({}, None),  # nothing to test
])
def test_each_gate(row, why):
    assert failed_gate(row, FRAMES) == why


def test_a_clip_that_fails_counts_at_the_worst_value_and_is_not_dropped():
    rows = [{**ROBOT, "exec_progress": 60.0, "motion_similarity": 0.5},
            {**ROBOT, "psnr": 8.0, "exec_progress": 90.0, "motion_similarity": 0.9},  # another scene
            {**ROBOT, "no_robot_frames": 41.0, "exec_progress": 30.0, "motion_similarity": 0.4}]  # no robot
    c = counted_values(rows, ("exec_progress", "motion_similarity"), FRAMES)
    assert c.values == {"exec_progress": pytest.approx(20.0), "motion_similarity": pytest.approx(0.5 / 3)}
    assert (c.counted, c.clips, dict(c.missed)) == (1, 3, {"scene": 1, "robot": 1})
    assert c.summary() == "1 of 3 clips counted (1: no robot, 1: not the clip's scene)"
    assert counted_values(rows, ("exec_sr",), FRAMES).values == {"exec_sr": None}  # a key no row has: not computed


def _entry(name: str, rows: list[dict]) -> Entry:
    columns = {n for n, _, _ in COLUMNS}
    means = {k: sum(r[k] for r in rows) / len(rows) for k in rows[0] if k in columns}
    cells = {n: Cell(means.get(n)) for n, _, _ in COLUMNS}
    return Entry(name, None, False, "h2r", "sim-h2r/test", "", len(rows), cells, "",
                 counted=counted_values(rows, SIM_RULE, FRAMES))


def test_another_clips_video_and_a_robotless_video_rank_below_a_method_that_barely_moves():
    """issue 28: another clip's robot video moved the objects (exec SR 16.7) and copy-human's pose read pushed
    something (progress 1.4 above masquerade's 0.1); neither shows a robot in the clip's scene."""
    clip = {"exec_sr": 0.0, "exec_progress": 0.2, "motion_similarity": 0.3, "trajectory_error_cm": 20.0}
    method = _entry("masquerade", [{**ROBOT, **clip}] * 4)
    other = _entry("another clip's video", [{**ROBOT, "psnr": 11.0, "exec_sr": 100.0, "exec_progress": 100.0,
                                             "motion_similarity": 0.7, "trajectory_error_cm": 5.0}] * 4)
    human = _entry("copy-human", [{**ROBOT, "no_robot_frames": 41.0, "exec_sr": 0.0, "exec_progress": 2.0,
                                   "motion_similarity": 0.4, "trajectory_error_cm": 30.0}] * 4)
    still = _entry("still", [{**ROBOT, "exec_sr": 0.0, "exec_progress": 0.0, "motion_similarity": 0.0,
                              "trajectory_error_cm": 10.0}] * 4)
    ranked = rank_entries([other, human, still, method], simulated=True)
    assert ranked[0].method == "masquerade" and ranked[0].rank == 1 and all(e.rank > 1 for e in ranked[1:])
    assert other.cells["exec_sr"].value == 100.0  # the measured numbers stand; only the rule reads the gates
    assert "0 of 4 clips counted (4: not the clip's scene)" in other.tags
    assert "0 of 4 clips counted (4: no robot)" in human.tags
    assert not [t for t in method.tags if "counted" in t]


def test_a_submission_is_counted_from_its_own_rows(synth):
    sub = synth.submission("partly", seed=1, exec_sr=[100, 100, 0, 0])
    rows = sub["metrics"]["per_clip"]
    rows[0]["psnr"], rows[1]["no_robot_frames"] = SCENE_PSNR_DB - 1.0, 41.0
    entry = entry_from_submission(sub)
    assert entry.cells["exec_sr"].value == 50.0  # the aggregate, as submitted
    assert entry.rule_value("exec_sr") == 0.0 and entry.counted.counted == 2
    assert entry.rule_value("fvd") == entry.cells["fvd"].value  # not a rule key: the cell ranks
