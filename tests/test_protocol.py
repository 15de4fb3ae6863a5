import numpy as np
import pytest

from h2r_bench.errors import TooShortError
from h2r_bench.protocol import PROTOCOL, ClipSpec, clip_starts, conform_frames, nearest_indices, resize_cover_crop


def test_protocol_constants():
    assert PROTOCOL.clip_shape == (41, 224, 416, 3) and PROTOCOL.fps == 8 and PROTOCOL.span_s == 5.0


def test_nearest_ties_go_earlier():
    ts = np.array([0.0, 1.0, 2.0])
    assert nearest_indices(ts, np.array([0.5, 0.51, 1.49, 1.5, 5.0, -1.0])).tolist() == [0, 1, 1, 1, 2, 0]


def test_clip_starts_counts_and_spacing():
    ts30 = lambda seconds: np.arange(int(seconds * 30) + 1) / 30  # noqa: E731
    assert clip_starts(ts30(5.0)) == [0.0]
    assert len(clip_starts(ts30(10.1))) == 1  # two clips need 5.125 s + 5.0 s = 10.125 s
    assert len(clip_starts(ts30(10.2))) == 2
    starts = clip_starts(ts30(20.5))
    assert len(starts) == 4 and starts[0] == 0 and starts[-1] == pytest.approx(20.5 - 5.0)
    assert np.allclose(np.diff(starts), np.diff(starts)[0])  # equal intervals
    assert clip_starts(ts30(20.5), max_clips=2) == [0.0, pytest.approx(15.5)]


def test_too_short_names_the_source():
    with pytest.raises(TooShortError, match=r"clip.mp4: lasts 4.00 s"):
        clip_starts(np.arange(121) / 30, source="clip.mp4")


@pytest.mark.parametrize("shape", [(240, 426), (480, 640), (100, 100), (224, 416), (720, 1280)])
def test_resize_cover_crop_keeps_aspect_and_centre(shape):
    h, w = shape
    frame = np.zeros((h, w, 3), np.uint8)
    frame[h // 2 - h // 10 : h // 2 + h // 10, w // 2 - h // 10 : w // 2 + h // 10] = 255  # centred square
    out = resize_cover_crop(frame, 416, 224)
    assert out.shape == (224, 416, 3)
    ys, xs = np.nonzero(out[..., 0] > 127)
    assert abs(ys.mean() - 111.5) < 2 and abs(xs.mean() - 207.5) < 2  # still centred
    assert abs((np.ptp(xs) + 1) / (np.ptp(ys) + 1) - 1.0) < 0.1  # a square stays square


def test_conform_frames_resamples_by_time():
    frames = np.stack([np.full((10, 10, 3), i, np.uint8) for i in range(200)])
    clip = conform_frames(frames, fps=24, spec=ClipSpec(num_frames=5, fps=8, width=8, height=8))
    assert clip[:, 0, 0, 0].tolist() == [0, 3, 6, 9, 12]
