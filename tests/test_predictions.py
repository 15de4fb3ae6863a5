import numpy as np
import pytest

from h2r_bench.errors import PredictionError
from h2r_bench.predictions import check_predictions, load_prediction, write_prediction
from h2r_bench.video import write_video


def test_every_problem_is_listed(tmp_path):
    ids = ["a", "b", "c", "d"]
    good = np.zeros((41, 224, 416, 3), np.uint8)
    write_prediction(tmp_path, "a", good)
    write_video(tmp_path / "b.mp4", good[:30], fps=8)  # wrong frame count
    write_video(tmp_path / "c.mp4", np.zeros((41, 240, 320, 3), np.uint8), fps=10)  # wrong size and fps
    write_prediction(tmp_path, "zzz", good)  # not in the split
    write_video(tmp_path / "A.mp4", good, fps=8)  # duplicate of a, by case
    with pytest.raises(PredictionError) as err:
        check_predictions(tmp_path, ids)
    text = str(err.value)
    assert "duplicate clip id a: A.mp4, a.mp4" in text
    assert "1 missing: d" in text and "1 not in the split: zzz.mp4" in text
    assert "b.mp4: 30 frames (expected 41)" in text
    assert "c.mp4: 10 fps (expected 8), 320x240 (expected 416x224)" in text
    assert "--resample" in text


def test_resample_conforms(tmp_path):
    frames = np.stack([np.full((240, 320, 3), i, np.uint8) for i in range(130)])
    write_video(tmp_path / "x.mp4", frames, fps=24)
    check_predictions(tmp_path, ["x"], resample=True)
    clip = load_prediction(tmp_path, "x", resample=True)
    assert clip.shape == (41, 224, 416, 3)
    assert clip[:, 100, 100, 0].tolist() == [3 * k for k in range(41)]


def test_other_shards_are_not_extra(tmp_path):
    good = np.zeros((41, 224, 416, 3), np.uint8)
    for c in ("a", "b"):
        write_prediction(tmp_path, c, good)
    check_predictions(tmp_path, ["a"], split_ids=["a", "b"])
    with pytest.raises(PredictionError, match="not in the split: b.mp4"):
        check_predictions(tmp_path, ["a"])


def test_clip_ids_cannot_leave_the_folder(tmp_path):
    from h2r_bench.predictions import prediction_path

    for bad in ("../escape", "/abs", "a/b", ".hidden", ""):
        with pytest.raises(ValueError, match="is not allowed"):
            prediction_path(tmp_path, bad)


def test_a_misnamed_file_is_matched_to_the_missing_clip(tmp_path):
    """issue 30: sim-h2r-tiny-00000.mp4 (five digits) is the missing sim-h2r-tiny-000000, which the error names."""
    ids = [f"sim-h2r-tiny-{i:06d}" for i in range(4)]
    good = np.zeros((41, 224, 416, 3), np.uint8)
    for i in range(1, 4):
        write_prediction(tmp_path, ids[i], good)
    write_prediction(tmp_path, "sim-h2r-tiny-00000", good)
    with pytest.raises(PredictionError, match=r"sim-h2r-tiny-00000\.mp4: did you mean sim-h2r-tiny-000000\.mp4\?"):
        check_predictions(tmp_path, ids)


def test_resample_limits_and_messages_follow_the_protocol(tmp_path):
    """issue 30: a wrong frame count sent the user to --resample, which then refused 30 frames at 8 FPS and 41 at
    30 FPS as "too short (5.12 s)" while the help says 5 s. Both say the protocol's rule; what it accepts it conforms."""
    import numpy as np

    from h2r_bench.errors import PredictionError
    from h2r_bench.predictions import check_predictions, load_prediction
    from h2r_bench.video import write_video

    frames = lambda n: np.zeros((n, 224, 416, 3), np.uint8)  # noqa: E731
    short = tmp_path / "short"
    write_video(short / "a.mp4", frames(30), fps=8)
    write_video(short / "b.mp4", frames(41), fps=30)
    for resample in (False, True):
        with pytest.raises(PredictionError) as info:
            check_predictions(short, ["a", "b"], resample=resample)
        text = str(info.value)
        assert "a clip needs 5.00 s (41 frames at 8 FPS)" in text and "5.12" not in text
        assert "pass --resample" not in text  # it could not help
    five = tmp_path / "five"
    write_video(five / "c.mp4", frames(151), fps=30)  # 151 frames at 30 fps span 5 s: accepted and conformed
    with pytest.raises(PredictionError, match="pass --resample"):
        check_predictions(five, ["c"])
    check_predictions(five, ["c"], resample=True)
    assert load_prediction(five, "c", resample=True).shape == (41, 224, 416, 3)
