"""PSNR / SSIM / MSE against scikit-image (SSIM to 1e-6 relative, MSE exact), the PSNR cap, the device path,
Metric vs functional."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from skimage.metrics import mean_squared_error as sk_mse
from skimage.metrics import peak_signal_noise_ratio as sk_psnr
from skimage.metrics import structural_similarity as sk_ssim

from h2r_bench.metrics.metric_classes import PixelMetrics
from h2r_bench.metrics.pixel import (
    PSNR_CAP_DB,
    frame_metrics,
    pixel_metrics,
    pixel_metrics_torch,
    sse_frames,
)

# Settings under which scikit-image computes torchmetrics' SSIM window (Gaussian 11 x 11, sigma 1.5,
# population covariances); scikit-image leaves out the 5-pixel border, as h2r-bench does.
SK_SSIM = dict(channel_axis=-1, data_range=1.0, gaussian_weights=True, sigma=1.5, use_sample_covariance=False)


def _pair(make_clip, num_frames=4, height=64, width=96, seed=0, noise=25):
    rng = np.random.default_rng(seed)
    ref = make_clip(num_frames, height, width, seed=seed)
    pred = np.clip(ref.astype(int) + rng.integers(-noise, noise + 1, size=ref.shape), 0, 255).astype(np.uint8)
    pred[:, height // 3 : height // 2, width // 4 : width // 2] = 200  # a structured error too
    return pred, ref


def _sk_frames(pred, ref):
    p, r = pred / 255.0, ref / 255.0
    return {
        "psnr": np.array([sk_psnr(r[t], p[t], data_range=1.0) for t in range(len(p))]),
        "ssim": np.array([sk_ssim(r[t], p[t], **SK_SSIM) for t in range(len(p))]),
        "mse": np.array([sk_mse(r[t], p[t]) for t in range(len(p))]),
    }


@pytest.mark.parametrize(("height", "width", "seed"), [(64, 96, 0), (224, 416, 1)], ids=["small", "protocol-size"])
def test_frames_agree_with_scikit_image(make_clip, height, width, seed):
    pred, ref = _pair(make_clip, 3, height, width, seed)
    ours = frame_metrics(torch.from_numpy(pred), torch.from_numpy(ref))  # torch or numpy input
    ref_values = _sk_frames(pred, ref)
    np.testing.assert_allclose(ours["mse"], ref_values["mse"], rtol=1e-12)
    np.testing.assert_allclose(ours["psnr"], ref_values["psnr"], rtol=1e-12)
    np.testing.assert_allclose(ours["ssim"], ref_values["ssim"], rtol=1e-6)  # the goal; measured ~1e-14
    assert np.max(np.abs(ours["ssim"] - ref_values["ssim"]) / np.abs(ref_values["ssim"])) < 1e-10


def test_ssim_near_zero_and_negative_still_matches(make_clip):
    rng = np.random.default_rng(7)
    ref = rng.integers(0, 256, size=(2, 48, 64, 3), dtype=np.uint8)
    pred = (255 - ref).astype(np.uint8)  # anti-correlated: SSIM < 0
    pred[1] = rng.integers(0, 256, size=pred[1].shape, dtype=np.uint8)  # independent noise: SSIM ~ 0
    ours = frame_metrics(pred, ref)["ssim"]
    ref_values = _sk_frames(pred, ref)["ssim"]
    assert ours[0] < 0
    np.testing.assert_allclose(ours, ref_values, rtol=1e-9, atol=1e-12)


def test_mse_is_exact_integer_arithmetic():
    rng = np.random.default_rng(8)
    pred, ref = (rng.integers(0, 256, size=(3, 224, 416, 3), dtype=np.uint8) for _ in range(2))
    sse = sse_frames(pred, ref)
    exact = ((pred.astype(np.int64) - ref.astype(np.int64)) ** 2).reshape(3, -1).sum(axis=1)
    np.testing.assert_array_equal(sse, exact)
    assert sse.dtype == np.int64
    np.testing.assert_array_equal(frame_metrics(pred, ref)["mse"], exact / (255.0**2 * 224 * 416 * 3))


def test_device_path_gives_the_same_numbers(make_clip):
    pred, ref = _pair(make_clip, 3, 64, 96, seed=9)
    pred[1] = ref[1]  # an identical frame scores SSIM 1 on both paths
    ours = pixel_metrics(pred, ref)
    dev = pixel_metrics_torch(torch.from_numpy(pred), torch.from_numpy(ref), frames_per_chunk=2)
    assert dev["mse"] == ours["mse"] and dev["psnr"] == pytest.approx(ours["psnr"], rel=1e-14)
    assert dev["ssim"] == pytest.approx(ours["ssim"], rel=1e-12)


def test_clip_is_mean_over_frames_and_split_mean_over_clips(make_clip):
    clips = [_pair(make_clip, 4, seed=s, noise=10 + 10 * s) for s in range(3)]
    per_clip = [pixel_metrics(p, r) for p, r in clips]
    for (p, r), values in zip(clips, per_clip):
        sk = _sk_frames(p, r)
        for name in ("psnr", "ssim", "mse"):
            assert values[name] == pytest.approx(sk[name].mean(), rel=1e-6)

    metric = PixelMetrics()
    for p, r in clips:
        metric.update(p, r)
    split = metric.compute()
    for name in ("psnr", "ssim", "mse"):
        assert float(split[name]) == pytest.approx(np.mean([v[name] for v in per_clip]), rel=1e-12)

    # Two "processes" reduced with the declared dist_reduce_fx ("sum") give the same split values.
    rank0, rank1 = PixelMetrics(), PixelMetrics()
    rank0.update(np.stack([clips[0][0], clips[1][0]]), np.stack([clips[0][1], clips[1][1]]))  # a batch of two
    rank1.update(*clips[2])
    rank0.merge_state(rank1)
    merged = rank0.compute()
    for name in ("psnr", "ssim", "mse"):
        assert float(merged[name]) == pytest.approx(float(split[name]), rel=1e-12)
    assert int(rank0.num_clips) == 3


def test_ground_truth_scores_mse_0_ssim_1_psnr_cap(make_clip):
    clip = make_clip(5, 224, 416, seed=4)
    values = pixel_metrics(clip, clip.copy())
    assert values == {"psnr": PSNR_CAP_DB, "ssim": 1.0, "mse": 0.0}
    assert PSNR_CAP_DB == 100.0
    json.dumps(values, allow_nan=False)  # never inf / nan in JSON


def test_psnr_cap_is_a_floor_on_frame_mse(make_clip):
    ref = make_clip(2, 224, 416, seed=5)
    pred = ref.copy()
    pred[0, 0, 0, 0] ^= 1  # one LSB in one channel: MSE = (1/255)^2 / (224*416*3) ~ 5.5e-11 < 1e-10
    frames = frame_metrics(torch.from_numpy(pred), torch.from_numpy(ref))
    assert frames["mse"][0] < 1e-10
    assert frames["psnr"].tolist() == [PSNR_CAP_DB, PSNR_CAP_DB]
    pred[0, :10] = 0  # a real error stays below the cap and matches scikit-image
    frames = frame_metrics(torch.from_numpy(pred), torch.from_numpy(ref))
    assert frames["psnr"][0] == pytest.approx(sk_psnr(ref[0] / 255.0, pred[0] / 255.0, data_range=1.0), rel=1e-12)


def test_ssim_is_per_frame_not_volumetric(make_clip):
    pred, ref = _pair(make_clip, 4, seed=6)
    shuffled = [2, 0, 3, 1]
    forward = frame_metrics(torch.from_numpy(pred), torch.from_numpy(ref))["ssim"]
    permuted = frame_metrics(torch.from_numpy(pred[shuffled]), torch.from_numpy(ref[shuffled]))["ssim"]
    np.testing.assert_array_equal(forward[shuffled], permuted)


def test_input_checks():
    with pytest.raises(ValueError, match="same shape"):
        pixel_metrics(np.zeros((2, 32, 32, 3), np.uint8), np.zeros((3, 32, 32, 3), np.uint8))
    with pytest.raises(ValueError, match="uint8"):
        pixel_metrics(np.zeros((2, 32, 32, 3), np.float32), np.zeros((2, 32, 32, 3), np.float32))
    with pytest.raises(ValueError, match="one clip"):
        pixel_metrics(np.zeros((1, 2, 32, 32, 3), np.uint8), np.zeros((1, 2, 32, 32, 3), np.uint8))
    with pytest.raises(ValueError, match="no clips"), pytest.warns(UserWarning, match="before the ``update``"):
        PixelMetrics().compute()
