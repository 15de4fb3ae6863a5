"""The evaluator's motion and trajectory metrics rank broken videos below the reference (issue 18's hand-made cases)
and say why they are n/a on a split without robot state; a prediction of the wrong length is the usual clear error."""

from __future__ import annotations

import numpy as np
import pytest

from h2r_bench.dataset.loader import PairedClipDataset
from h2r_bench.errors import PredictionError
from h2r_bench.evaluate import EvalConfig, evaluate
from h2r_bench.predictions import write_prediction
from h2r_bench.splits import resolve_split

MOTION = ("motion_similarity", "dynamic_degree")
TRAJECTORY = ("trajectory_error_cm", "trajectory_similarity", "gripper_agreement", "no_robot_frames")


def _probes(robot: np.ndarray, human: np.ndarray, seed: int) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    return {"reference": robot, "reversed": robot[::-1].copy(), "shuffled": robot[rng.permutation(len(robot))],
            "still": np.repeat(robot[:1], len(robot), 0), "copy-human": human}


@pytest.fixture(scope="module")
def scored(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("validity")
    split = resolve_split("sim-h2r/tiny")
    ids = split.clip_ids[:2]
    dataset = PairedClipDataset(split.root)
    results = {}
    names = list(_probes(*(dataset.clip(ids[0]).robot,) * 2, 0))
    for name in names:
        for i, cid in enumerate(ids):
            clip = dataset.clip(cid)
            write_prediction(tmp / name, cid, _probes(clip.robot, clip.human, i)[name])
        config = EvalConfig(cache_dir=tmp / "cache", progress=False, bootstrap_samples=20, fvd_bootstrap_samples=0)
        results[name] = evaluate(tmp / name, split, config=config, clip_ids=ids)["aggregates"]
    return results


def test_the_reference_is_best_on_every_motion_and_trajectory_metric(scored):
    from h2r_bench.metrics import METRICS

    ref = scored["reference"]
    assert ref["motion_similarity"]["value"] == ref["dynamic_degree"]["value"] == 1.0
    for name in (*MOTION, *TRAJECTORY):
        better = METRICS[name].higher_is_better
        for probe, agg in scored.items():
            if probe != "reference":
                assert (agg[name]["value"] <= ref[name]["value"]) if better else (agg[name]["value"] >= ref[name]["value"]), \
                    (name, probe, agg[name]["value"], ref[name]["value"])
    assert ref["trajectory_error_cm"]["value"] == ref["trajectory_error_cm"]["floor"]["value"] < 2.0


def test_still_reversed_shuffled_and_the_human_video_score_far_below(scored):
    for probe in ("reversed", "shuffled", "still", "copy-human"):
        agg = scored[probe]
        assert agg["motion_similarity"]["value"] < 0.5, probe
        assert agg["trajectory_error_cm"]["value"] > 3 * scored["reference"]["trajectory_error_cm"]["value"], probe
        assert agg["trajectory_similarity"]["value"] < 0.5 * scored["reference"]["trajectory_similarity"]["value"], probe
    assert scored["still"]["motion_similarity"]["value"] == 0.0 and scored["still"]["dynamic_degree"]["value"] < 0.05
    assert scored["copy-human"]["no_robot_frames"]["value"] > 30  # no gripper in a human video: counted, not dropped
    assert scored["reference"]["no_robot_frames"]["value"] == 0.0


def test_embodiment_looks_at_the_arm(scored):
    """The shipped arm judge on the crops at the robot's mask: the human video (no robot at all) at least 30 points
    below the reference (whole-frame CLIP gave it 99.85)."""
    ref, human = scored["reference"]["embodiment"], scored["copy-human"]["embodiment"]
    assert ref["components"] == human["components"] == ["arm_similarity"]
    assert ref["value"] == pytest.approx(100.0)
    assert human["value"] <= ref["value"] - 30, human["value"]


def test_trajectory_metrics_are_na_with_the_reason_on_a_split_without_robot_state(tmp_path):
    from h2r_bench.dataset.writer import write_paired_dataset
    from h2r_bench.synthetic import synthetic_clips

    root = write_paired_dataset(tmp_path / "real", synthetic_clips(2), "h2r-bench/real-format", progress=False)
    split = resolve_split(str(root))
    dataset = PairedClipDataset(split.root)
    for cid in split.clip_ids:
        write_prediction(tmp_path / "pred", cid, dataset.clip(cid).robot)
    agg = evaluate(tmp_path / "pred", split, config=EvalConfig(cache_dir=tmp_path / "cache", progress=False,
                                                               bootstrap_samples=10, fvd_bootstrap_samples=0))["aggregates"]
    for name in TRAJECTORY:
        assert agg[name]["value"] is None and "not a sim split" in agg[name]["reason"], agg[name]
    assert agg["motion_similarity"]["value"] == 1.0 and agg["dynamic_degree"]["value"] == 1.0


def test_a_prediction_of_the_wrong_length_is_the_clear_error(tmp_path):
    split = resolve_split("sim-h2r/tiny")
    ids = split.clip_ids[:2]
    dataset = PairedClipDataset(split.root)
    write_prediction(tmp_path / "pred", ids[0], dataset.clip(ids[0]).robot)
    write_prediction(tmp_path / "pred", ids[1], dataset.clip(ids[1]).robot[:30])
    with pytest.raises(PredictionError, match="30 frames"):
        evaluate(tmp_path / "pred", split, config=EvalConfig(cache_dir=tmp_path / "cache", progress=False), clip_ids=ids)
