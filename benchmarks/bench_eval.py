"""The real evaluator (`h2r-bench eval`) against its floor, the bare I3D forwards, interleaved in one run.

For each clip count N (the first N clips of the split, predictions = the human videos, i.e.
``copy-human``), in this order, each in a fresh process:

1. floor, cold: the I3D forwards of the 2N videos (generated + reference) a cold evaluation needs;
   the process decodes and resizes each clip outside the timed region and times only ``model(x)``;
2. ``h2r-bench eval`` with an empty feature cache (wall time from process start to exit);
3. floor, warm: the N forwards of the generated videos;
4. ``h2r-bench eval`` again on the cache the cold run filled.

Ratios eval / floor are the figures (the machine is shared: compare ratios inside one run). Each row
also gives the peak RSS of the process (``wait4``), the time from process start to the evaluator's
first clip (the progress bar's first appearance on stderr) and the load average. With
``--device cuda`` the evaluator runs on the GPU and nvidia-smi is sampled for utilisation; clips/s
are reported. ``--ssim`` times the SSIM candidates on one clip against scikit-image. ``--parts`` times each
part of a clip's evaluation in one process, interleaved clip by clip (decode, PSNR/SSIM/MSE, the optical
flow of the motion metrics, the pose estimator's read of the trajectory metrics in its current form and
in the form it had before issue 18 (default memory layout, ``no_grad``, a forward-difference Jacobian in the
kinematic fit), the I3D forward), and gives each as a
share of a warm evaluation's per-clip work. Each evaluation here gets a cache home of its own
(``H2R_BENCH_CACHE``): the trajectory reads are cached there, not under ``--cache-dir``; the compiled Panda of
the pose estimator (``models/``, made once per machine) is copied in.

    .venv/bin/python benchmarks/bench_eval.py --clips 12 50          # sim-h2r/test, CPU
    .venv/bin/python benchmarks/bench_eval.py --clips 12 --device cuda
    .venv/bin/python benchmarks/bench_eval.py --ssim                 # SSIM libraries, one clip
    .venv/bin/python benchmarks/bench_eval.py --clips 4 --phases warm --seed-cache CACHE  # warm only
    .venv/bin/python benchmarks/bench_eval.py --parts --clips 12       # per-part seconds per clip, one process
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

os.environ.setdefault("HF_HUB_OFFLINE", "1")
EVAL = [sys.executable, "-m", "h2r_bench.cli", "eval"]


def _load() -> str:
    return "/".join(f"{x:.1f}" for x in os.getloadavg())


def make_predictions(split_name: str, clip_ids: list[str], folder: Path) -> None:
    """copy-human predictions (the human video of each clip), written once."""
    from h2r_bench.dataset.layout import HUMAN_KEY
    from h2r_bench.dataset.loader import PairedClipDataset
    from h2r_bench.predictions import prediction_path, write_prediction
    from h2r_bench.splits import resolve_split

    split = resolve_split(split_name)
    dataset = PairedClipDataset(split.root)
    for clip_id in clip_ids:
        if not prediction_path(folder, clip_id).is_file():
            write_prediction(folder, clip_id, dataset.video(clip_id, HUMAN_KEY))


def _subset(all_preds: Path, clip_ids: list[str], folder: Path) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    for clip_id in clip_ids:
        link = folder / f"{clip_id}.mp4"
        if not link.exists():
            link.symlink_to(all_preds / f"{clip_id}.mp4")
    return folder


def floor_child(split_name: str, pred_dir: Path, count: int, with_reference: bool, device: str) -> dict:
    """In this fresh process: time only the I3D forwards of the clips (inputs prepared untimed)."""
    import torch

    from h2r_bench.dataset.loader import PairedClipDataset
    from h2r_bench.metrics.fvd import I3DFeatureExtractor, as_network_input, i3d_input
    from h2r_bench.predictions import load_prediction
    from h2r_bench.splits import resolve_split

    split = resolve_split(split_name)
    dataset = PairedClipDataset(split.root)
    extractor = I3DFeatureExtractor(device=device)
    forward = forward_cpu = 0.0
    for clip_id in split.clip_ids[:count]:
        videos = [load_prediction(pred_dir, clip_id)] + ([dataset.video(clip_id)] if with_reference else [])
        for video in videos:
            x = as_network_input(i3d_input(video)[None])
            if device != "cpu":
                torch.cuda.synchronize()
            t0, c0 = time.perf_counter(), time.process_time()
            extractor.forward(x)
            if device != "cpu":
                torch.cuda.synchronize()
            forward += time.perf_counter() - t0
            forward_cpu += time.process_time() - c0
    return {"forward_s": forward, "forward_cpu_s": forward_cpu, "forwards": count * (2 if with_reference else 1), "threads": torch.get_num_threads()}


class _GpuSampler:
    """nvidia-smi utilisation samples every 200 ms while a measurement runs."""

    def __init__(self):
        self.samples: list[float] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self):
        while not self._stop.is_set():
            query = ["nvidia-smi", "--query-gpu=utilization.gpu", "--format=csv,noheader,nounits", "-i", "0"]
            out = subprocess.run(query, capture_output=True, text=True)
            if out.returncode == 0 and out.stdout.strip():
                self.samples.append(float(out.stdout.split()[0]))
            self._stop.wait(0.2)

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join()


def _cpu_seconds(pid: int) -> float | None:
    """CPU time (user + system, all threads) a running process has used so far (Linux /proc)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return None


def _measure(cmd: list[str], marker: str | None = None, gpu: bool = False, env: dict | None = None) -> dict:
    """Run ``cmd``; wall time, peak RSS (wait4) and the time until ``marker`` first appears on stderr."""
    start = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env)
    seen: dict[str, float] = {}
    stderr_tail = bytearray()

    def watch():
        buffer = b""
        while chunk := proc.stderr.read1(4096):
            buffer = (buffer + chunk)[-4096:]
            stderr_tail.extend(chunk)
            del stderr_tail[:-20000]
            if marker and "first" not in seen and marker.encode() in buffer:
                seen["first"] = time.perf_counter() - start
                seen["first_cpu"] = _cpu_seconds(proc.pid)

    watcher = threading.Thread(target=watch, daemon=True)
    watcher.start()
    sampler = _GpuSampler() if gpu else None
    if sampler:
        sampler.__enter__()
    stdout = proc.stdout.read()
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - start
    if sampler:
        sampler.__exit__()
    watcher.join()
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode != 0:
        sys.exit(f"{' '.join(cmd)} failed ({proc.returncode}):\n{stderr_tail.decode(errors='replace')[-3000:]}")
    out = {"wall_s": wall, "peak_rss_mb": usage.ru_maxrss / 1024.0, "first_clip_s": seen.get("first"),
           "first_clip_cpu_s": seen.get("first_cpu"), "cpu_s": usage.ru_utime + usage.ru_stime,
           "stdout": stdout.decode(errors="replace")}
    if sampler:
        out["gpu_util_mean"] = sum(sampler.samples) / len(sampler.samples) if sampler.samples else None
    return out


def bench(args) -> None:
    from h2r_bench.splits import data_home, resolve_split

    split = resolve_split(args.split)
    data = data_home()  # the splits stay where they are when each evaluation gets a cache home of its own
    work = Path(args.workdir or tempfile.mkdtemp(prefix="bench_eval_"))
    all_preds = work / "predictions-all"
    biggest = max(args.clips)
    if biggest > len(split.clip_ids):
        sys.exit(f"--clips {biggest}: {split.name} has {len(split.clip_ids)} clips")
    t0 = time.perf_counter()
    make_predictions(split.name, split.clip_ids[:biggest], all_preds)
    print(f"copy-human predictions for {biggest} clips of {split.name} in {time.perf_counter() - t0:.0f} s; "
          f"device {args.device}; {os.cpu_count()} CPUs; load {_load()} (1/5/15 min)", flush=True)
    gpu = args.device.startswith("cuda")
    if gpu and shutil.which("nvidia-smi") is None:
        print("no nvidia-smi: GPU utilisation stays open")
    rows = []
    for count in args.clips:
        for rep in range(args.repeats):
            pred_dir = _subset(all_preds, split.clip_ids[:count], work / f"n{count}" / "predictions")
            cache = work / f"n{count}" / f"cache-{rep}"
            shutil.rmtree(cache, ignore_errors=True)
            if "cold" not in args.phases:
                if not args.seed_cache:
                    sys.exit("--phases warm alone needs --seed-cache DIR (a feature cache holding these clips)")
                shutil.copytree(args.seed_cache, cache)
            result = {}
            for phase, with_ref in (("cold", True), ("warm", False)):
                if phase not in args.phases:
                    continue
                load_before = _load()
                floor_cmd = [sys.executable, __file__, "--floor", str(count), "--split", split.name, "--pred",
                             str(pred_dir), "--device", args.device] + (["--with-reference"] if with_ref else [])
                floor = _measure(floor_cmd)
                floor.update(json.loads(floor.pop("stdout").strip().splitlines()[-1]))
                eval_cmd = EVAL + ["--pred", str(pred_dir), "--split", split.name, "--limit", str(count),
                                   "--out", str(work / f"n{count}-{phase}"),  # eval refuses to overwrite results
                                   "--cache-dir", str(cache), "--device", args.device]
                home = work / f"n{count}" / f"home-{rep}"
                _compiled_panda(home)
                if phase == "warm":  # a new model on a split seen before: the references' reads stay, its own go
                    _forget_prediction_reads(split, pred_dir, split.clip_ids[:count], home)
                evaluation = _measure(eval_cmd, marker=f"evaluating {split.name}", gpu=gpu,
                                      env={**os.environ, "H2R_BENCH_CACHE": str(home), "H2R_BENCH_DATA": str(data)})
                evaluation.pop("stdout")
                result[phase] = {"floor": floor, "eval": evaluation, "load": f"{load_before} -> {_load()}"}
                ratio = evaluation["wall_s"] / floor["forward_s"]
                cpu_ratio = evaluation["cpu_s"] / floor["forward_cpu_s"]
                line = (f"N={count:>3} {phase}: eval {evaluation['wall_s']:7.1f} s / floor {floor['forward_s']:7.1f} s "
                        f"({floor['forwards']} forwards) = {ratio:.3f}x (CPU time {cpu_ratio:.3f}x); first clip after "
                        f"{evaluation['first_clip_s'] or float('nan'):.2f} s ({evaluation['first_clip_cpu_s'] or float('nan'):.2f} "
                        f"CPU-s); peak RSS eval {evaluation['peak_rss_mb']:.0f} "
                        f"MB, floor {floor['peak_rss_mb']:.0f} MB; clips/s {count / evaluation['wall_s']:.3f}; "
                        f"load {result[phase]['load']}")
                if gpu:
                    util = evaluation.get("gpu_util_mean")
                    line += f"; GPU util {util:.0f}%" if util is not None else "; GPU util open"
                print(line, flush=True)
            rows.append({"clips": count, "repeat": rep, **result})
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1))
    print("\nratio = wall time of `h2r-bench eval` (process start to exit) / the I3D forwards alone "
          "(the floor; its process start, model load and decoding are not counted). CPU time: the same with "
          "CPU seconds (all threads) instead of wall seconds, less sensitive to other users of the machine.")
    if not gpu:
        print("GPU figures (--device cuda: GPU utilisation, clips/s) are open: run with --device cuda on a GPU machine.")


def _compiled_panda(home: Path) -> None:
    """The compiled Panda of the pose estimator's fit in ``home`` (made once per machine, not per split: a cold run
    here is a split seen for the first time, on a machine that has evaluated before)."""
    from h2r_bench.policy.kinematics import panda_model
    from h2r_bench.splits import cache_home

    panda_model()  # compiled into this process's cache home if it was not there
    if not (home / "models").is_dir():
        shutil.copytree(cache_home() / "models", home / "models")


def _forget_prediction_reads(split, pred_dir: Path, clip_ids: list[str], home: Path) -> None:
    """Delete the cached trajectory reads of the predictions under ``home`` (those of the references stay)."""
    from h2r_bench.dataset.layout import load_clips, load_extras
    from h2r_bench.policy.reading import read_key
    from h2r_bench.predictions import load_prediction

    meta = {row["clip_id"]: row["meta"] for row in load_clips(split.root)}
    for clip_id in clip_ids:
        cams = load_extras(split.root, clip_id, keys=("camera_poses",))["camera_poses"]
        key = read_key(load_prediction(pred_dir, clip_id), cams, meta[clip_id].get("camera_fovy"))
        for path in home.glob(f"trajectories/*/{key}.npz"):
            path.unlink()


def parts(args) -> None:
    """Seconds per clip of each part of an evaluation, the clips interleaved in one process (caches cold)."""
    import numpy as np
    import torch

    from h2r_bench.dataset.layout import HUMAN_KEY, load_clips, load_extras
    from h2r_bench.dataset.loader import PairedClipDataset
    from h2r_bench.metrics.fvd import I3DFeatureExtractor, as_network_input, i3d_input
    from h2r_bench.metrics.motion import clip_flow, motion_metrics
    from h2r_bench.metrics.pixel import pixel_metrics
    from h2r_bench.policy.estimator import load_estimator
    from h2r_bench.splits import resolve_split

    split = resolve_split(args.split)
    count = max(args.clips)
    ids = split.clip_ids[:count]
    dataset = PairedClipDataset(split.root)
    meta = {row["clip_id"]: row["meta"] for row in load_clips(split.root)}
    extractor = I3DFeatureExtractor(device="cpu")
    new = load_estimator(camera=meta[ids[0]]["camera"])
    old = load_estimator(camera=meta[ids[0]]["camera"])
    old.net = old.net.to(memory_format=torch.contiguous_format)
    old.keypoints = _keypoints_before(old)
    import types

    old.kinematics.fit = types.MethodType(_fit_before, old.kinematics)
    times: dict[str, list[float]] = {}

    def timed(name, fn):
        t0 = time.perf_counter()
        out = fn()
        times.setdefault(name, []).append(time.perf_counter() - t0)
        return out

    print(f"{count} clips of {split.name}, CPU, torch threads {torch.get_num_threads()}, load {_load()}", flush=True)
    for clip_id in ids:
        pred = timed("decode (prediction + reference)", lambda: dataset.video(clip_id, HUMAN_KEY))  # copy-human
        ref = dataset.video(clip_id)
        timed("PSNR / SSIM / MSE", lambda: pixel_metrics(pred, ref))
        gen_flow = timed("optical flow, generated", lambda: clip_flow(pred))
        ref_flow = timed("optical flow, reference (cold only)", lambda: clip_flow(ref))
        timed("motion metrics from the flows", lambda: motion_metrics(gen_flow, ref_flow))
        cams = load_extras(split.root, clip_id, keys=("camera_poses",))["camera_poses"].astype(np.float64)
        fovy = meta[clip_id].get("camera_fovy")
        a = timed("pose-estimator read, now", lambda: new.estimate(ref, cams, fovy))
        b = timed("pose-estimator read, before issue 18", lambda: old.estimate(ref, cams, fovy))
        times.setdefault("read: |now - before| grip site, mm", []).append(1000 * float(np.abs(a.pos - b.pos).max()))
        x = i3d_input(pred)[None]
        timed("I3D forward, generated", lambda: extractor.forward(as_network_input(x)))
    mean = {k: float(np.mean(v)) for k, v in times.items()}
    warm = sum(mean[k] for k in ("decode (prediction + reference)", "PSNR / SSIM / MSE", "optical flow, generated",
                                  "motion metrics from the flows", "pose-estimator read, now", "I3D forward, generated"))
    for name, value in mean.items():
        share = "" if name.startswith("read:") else f"   {100 * value / warm:5.1f}% of a warm clip's work"
        print(f"  {name:<42} {value:8.3f}{'' if name.startswith('read:') else ' s'}{share}")
    print(f"  warm clip's work (decode, pixel, flow, motion, read, I3D)  {warm:.3f} s; estimator now / before = "
          f"{mean['pose-estimator read, now'] / mean['pose-estimator read, before issue 18']:.3f}; load {_load()}")


def _fit_before(self, uv: np.ndarray, camera_pose: np.ndarray, q0: np.ndarray, opening0: float,
        weights: np.ndarray | None = None, prior: float = 0.5, iterations: int = 12, huber_px: float = 4.0) -> Fit:
    """`PandaKinematics.fit` as it was before issue 18: a forward-difference Jacobian (8 extra kinematics per iteration).

    Minimises sum_k w_k rho(|proj_k(q, o) - uv_k|) + prior * |(q, 10 o) - (q0, 10 o0)|^2 (pixels^2
    per radian^2; the prior keeps redundant joints where they were), rho the Huber loss, by damped
    Gauss-Newton with a forward-difference Jacobian, inside the joint limits. The observed fingertips are
    matched to the model's either way round (`FINGERTIPS`), re-decided at every iteration.
    """
    import numpy as np

    from h2r_bench.policy.kinematics import OPENING_MAX, Fit, _match_fingertips

    x = np.concatenate([np.asarray(q0, dtype=np.float64), [float(opening0) * 10]])
    x0 = x.copy()
    uv = np.array(uv, dtype=np.float64)  # copies: the fingertip matching may swap rows
    w = np.ones(len(uv)) if weights is None else np.array(weights, dtype=np.float64)
    lower = np.concatenate([self.rig.lower, [0.0]])
    upper = np.concatenate([self.rig.upper, [OPENING_MAX * 10]])

    def residual(v):
        return (self.keypoints_2d(v[:7], v[7] / 10, camera_pose) - uv).reshape(-1)

    def cost(v, res, wr):
        return float(np.sum(wr * res**2) + prior * np.sum((v - x0) ** 2))

    lam, eps = 1e-2, 1e-5
    r = residual(x)
    for _ in range(iterations):
        if _match_fingertips(r.reshape(-1, 2) + uv, uv, w):
            r = residual(x)
        dist = np.linalg.norm(r.reshape(-1, 2), axis=1)
        robust = np.where(dist <= huber_px, 1.0, huber_px / np.maximum(dist, 1e-9))
        wr = np.repeat(w * robust, 2)
        jac = np.empty((len(r), len(x)))
        for j in range(len(x)):  # one-sided differences that stay inside the limits
            step = np.zeros_like(x)
            step[j] = eps if x[j] + eps <= upper[j] else -eps
            jac[:, j] = (residual(x + step) - r) / step[j]
        h = jac.T @ (wr[:, None] * jac) + prior * np.eye(len(x))
        g = jac.T @ (wr * r) + prior * (x - x0)
        dx = -np.linalg.solve(h + lam * np.diag(np.diag(h) + 1e-9), g)
        cand = np.clip(x + dx, lower, upper)
        r_cand = residual(cand)
        if cost(cand, r_cand, wr) < cost(x, r, wr):
            x, r, lam = cand, r_cand, max(lam / 3, 1e-6)
            if np.max(np.abs(dx)) < 1e-5:
                break
        else:
            lam *= 5
    self.points(x[:7], x[7] / 10)
    pos, mat = self.grip()
    return Fit(x[:7].copy(), float(x[7] / 10), pos, mat, float(np.mean(np.linalg.norm(r.reshape(-1, 2), axis=1))))


def _keypoints_before(estimator):
    """KeypointEstimator.keypoints as it was before issue 18 (no_grad, default memory layout), for --parts."""
    import numpy as np
    import torch

    def keypoints(frames, with_spread: bool = False):
        x = torch.as_tensor(frames)
        x = x.float() / 255 if x.dtype == torch.uint8 else x.float()
        with torch.no_grad():
            outs = [estimator.net(x[i : i + 16]) for i in range(0, len(x), 16)]
        uv = torch.cat([o.uv for o in outs]).numpy().astype(np.float64)
        spread = torch.cat([o.spread for o in outs]).numpy().astype(np.float64)
        inside = torch.sigmoid(torch.cat([o.inside for o in outs])).numpy().astype(np.float64)
        weights = inside * (4.0 / np.maximum(spread, 4.0)) ** 2
        return (uv, weights, spread) if with_spread else (uv, weights)

    return keypoints


def ssim_candidates() -> None:
    """SSIM libraries on one sim-h2r/test clip (copy-human vs reference): CPU seconds and error vs scikit-image."""
    import numpy as np
    from skimage.metrics import structural_similarity

    from h2r_bench.dataset.layout import HUMAN_KEY
    from h2r_bench.dataset.loader import PairedClipDataset
    from h2r_bench.metrics.pixel import ssim_frames
    from h2r_bench.splits import resolve_split

    from h2r_bench.errors import H2RError

    try:
        split = resolve_split("sim-h2r/test")
    except H2RError:
        split = resolve_split("sim-h2r/tiny")
    dataset = PairedClipDataset(split.root)
    clip_id = split.clip_ids[0]
    ref, pred = dataset.video(clip_id), dataset.video(clip_id, HUMAN_KEY)
    sk = np.array([structural_similarity(ref[t] / 255.0, pred[t] / 255.0, channel_axis=-1, data_range=1.0,
                                         gaussian_weights=True, sigma=1.5, use_sample_covariance=False)
                   for t in range(len(ref))])

    def timed(name, fn):
        times = []
        for _ in range(3):
            t0 = time.thread_time()
            values = np.asarray(fn(), dtype=np.float64)
            times.append(time.thread_time() - t0)
        err = float(np.max(np.abs(values - sk) / np.abs(sk)))
        print(f"  {name:<44} {min(times):6.2f} CPU-s/clip   max rel. diff to scikit-image {err:.1e}")

    import cv2
    import torch

    cv2.setNumThreads(1)
    torch.set_num_threads(1)
    print(f"SSIM of one {ref.shape} clip, single thread, best of 3 ({split.name}, load {_load()})")
    timed("h2r-bench (OpenCV sepFilter2D, float64)", lambda: ssim_frames(pred, ref))

    def opencv_f32():
        k = cv2.getGaussianKernel(11, 1.5, cv2.CV_32F)
        out = []
        for x, y in zip(pred.astype(np.float32) / 255, ref.astype(np.float32) / 255):
            f = lambda a: cv2.sepFilter2D(a, -1, k, k, borderType=cv2.BORDER_REFLECT)  # noqa: E731
            ux, uy, uxx, uyy, uxy = f(x), f(y), f(x * x), f(y * y), f(x * y)
            c1, c2 = 1e-4, 9e-4
            s = ((2 * ux * uy + c1) * (2 * (uxy - ux * uy) + c2)) / ((ux * ux + uy * uy + c1) * (uxx - ux * ux + uyy - uy * uy + c2))
            out.append(s[5:-5, 5:-5].mean(dtype=np.float64))
        return out

    timed("OpenCV sepFilter2D, float32", opencv_f32)
    x = torch.from_numpy(pred).permute(0, 3, 1, 2).float() / 255
    y = torch.from_numpy(ref).permute(0, 3, 1, 2).float() / 255
    try:
        import pytorch_msssim

        timed("pytorch-msssim 1.0 (separable conv, float32)",
              lambda: pytorch_msssim.ssim(x, y, data_range=1.0, size_average=False).double().numpy())
    except ImportError:
        print("  pytorch-msssim not installed (pip install pytorch-msssim==1.0.0 to time it)")
    try:
        from torchmetrics.functional.image import structural_similarity_index_measure as tm_ssim

        def torchmetrics_valid():
            _, full = tm_ssim(x, y, gaussian_kernel=True, sigma=1.5, data_range=1.0, reduction="none",
                              return_full_image=True)
            return full[..., 5:-5, 5:-5].mean(dim=(1, 2, 3)).double().numpy()

        timed("torchmetrics 11x11 conv2d, float32 (before)", torchmetrics_valid)
    except ImportError:
        print("  torchmetrics not installed")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--split", default="sim-h2r/test")
    parser.add_argument("--clips", type=int, nargs="+", default=[12, 50])
    parser.add_argument("--repeats", type=int, default=1, help="measurement rounds per clip count")
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--workdir", type=Path, help="keep predictions and caches here (default: a temp dir)")
    parser.add_argument("--json", type=Path, help="also write the rows as JSON")
    parser.add_argument("--phases", nargs="+", choices=("cold", "warm"), default=["cold", "warm"])
    parser.add_argument("--seed-cache", type=Path, help="with --phases warm: copy this feature cache in first")
    parser.add_argument("--ssim", action="store_true", help="time the SSIM candidates instead")
    parser.add_argument("--parts", action="store_true", help="time each part of a clip's evaluation instead")
    parser.add_argument("--floor", type=int, help=argparse.SUPPRESS)
    parser.add_argument("--pred", type=Path, help=argparse.SUPPRESS)
    parser.add_argument("--with-reference", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    from h2r_bench.kernels import pin_cpu_kernels

    pin_cpu_kernels()  # every child (floor and `h2r-bench eval`) starts with the kernels the command line runs
    if args.floor is not None:
        print(json.dumps(floor_child(args.split, args.pred, args.floor, args.with_reference, args.device)))
    elif args.ssim:
        ssim_candidates()
    elif args.parts:
        parts(args)
    else:
        bench(args)


if __name__ == "__main__":
    main()
