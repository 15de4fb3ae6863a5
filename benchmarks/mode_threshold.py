"""Where to put verify's h2r first-frame threshold: how close genuine h2r videos come to the given first frame,
and how close first-frame copies stay after a lossy re-encode.

Two populations, per clip, against the reference's first robot frame (``hi2r``'s extra input):

* **h2r**: frame 0 of the baselines' h2r videos (``h2r-bench run --mode h2r`` of copy-human, masquerade-gt-pose,
  masquerade and mitty on ``sim-h2r/tiny`` and ``sim-epic/tiny``; ground-truth and its probes are not h2r
  methods, first-frame is hi2r only), and copy-human's output on the 50-clip splits present locally (its h2r
  video is the human video itself: decoded, no run);
* **copy**: the given first frame repeated 41 times, re-encoded with libx264 (yuv420p) at CRF 18, 23, 28 (and 35, 40)
  (and losslessly), decoded again: what a hi2r copy submitted as h2r looks like (the tiny splits and, where
  present, the 50-clip ``sim-h2r/test``; encode and decode only).

Measured per clip (``h2r_bench.leaderboard.mode_check.first_frame_evidence`` computes the same numbers):
``frame0_db``, the PSNR of frame 0 against the given frame; ``coarse_db``, the same on 8 x 8 block means (codec
noise averages out, a different picture does not); and ``still``, how many leading frames equal frame 0 to
within ``STILL_DB``.

    MUJOCO_GL=egl OMP_NUM_THREADS=1 .venv/bin/python benchmarks/mode_threshold.py --json /tmp/mode.json
    .venv/bin/python benchmarks/mode_threshold.py --copies-only        # no model runs
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

MODELS = ("copy-human", "masquerade-gt-pose", "masquerade", "mitty")
SPLITS = ("sim-h2r/tiny", "sim-epic/tiny")
COPY_SPLITS = ("sim-h2r/tiny", "sim-epic/tiny", "sim-h2r/test")
HUMAN_SPLITS = ("sim-h2r/test", "sim-epic/seen", "sim-epic/unseen")  # copy-human's h2r video: the human video
CRFS = (18, 23, 28, 35, 40)  # 35 and 40: beyond what a submitter would call a copy, to see the coarse check hold


def run_h2r(model: str, split: str, runs: Path) -> Path:
    """The predictions folder of ``h2r-bench run --model M --split S --mode h2r`` (reused when already there)."""
    out = runs / f"{split.replace('/', '_')}__{model}"
    if not (out / "metrics.json").is_file():
        h2r = Path(sys.executable).with_name("h2r-bench")
        cmd = [str(h2r), "run", "--model", model, "--split", split, "--mode", "h2r", "--out", str(out), "--no-progress"]
        if out.exists():
            cmd.append("--resume")
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    return out / "predictions"


def copy_video(first: np.ndarray, crf: int | None, tmp: Path) -> np.ndarray:
    """The given frame repeated for a clip, written (lossless when ``crf`` is None) and decoded again."""
    from h2r_bench.protocol import PROTOCOL
    from h2r_bench.video import read_video, write_video

    path = tmp / f"copy-{crf}.mp4"
    write_video(path, np.repeat(first[None], PROTOCOL.num_frames, axis=0), PROTOCOL.fps, lossless=crf is None,
                crf=crf or 0)
    return read_video(path)[0]


def summary(values: list[float]) -> dict[str, float]:
    a = np.asarray(values, float)
    return {"n": int(a.size), "min": float(a.min()), "median": float(np.median(a)), "max": float(a.max())}


def _present(split: str):
    """(local split, its dataset), or None with a line when the split is not on this machine (the 50-clip ones)."""
    from h2r_bench.dataset.loader import PairedClipDataset
    from h2r_bench.splits import resolve_split

    try:
        local = resolve_split(split)
    except Exception as err:
        print(f"{split}: skipped ({err})")
        return None
    return local, PairedClipDataset(local.root)


def _report(out: dict, kind: str, key: str, rows: list[dict]) -> None:
    out[kind][key] = rows
    pick = "max" if kind == "h2r" else "min"  # the row of each population nearest the other one
    print(f"{kind:4s} {key:36s} " + "  ".join(f"{k} {summary([r[k] for r in rows])[pick]:.1f}" for k in rows[0]),
          flush=True)


def measure(runs: Path, copies_only: bool) -> dict:
    from h2r_bench.dataset.layout import HUMAN_KEY
    from h2r_bench.leaderboard.mode_check import first_frame_evidence
    from h2r_bench.predictions import load_prediction

    out: dict = {"h2r": {}, "copy": {}}
    for split in () if copies_only else SPLITS:
        local, data = _present(split)
        for model in MODELS:
            pred = run_h2r(model, split, runs)
            _report(out, "h2r", f"{model} {split}",
                    [first_frame_evidence(load_prediction(pred, c), data.video(c)[0]) for c in local.clip_ids])
    for local, data in filter(None, map(_present, HUMAN_SPLITS)):
        _report(out, "h2r", f"copy-human {local.name}",
                [first_frame_evidence(data.video(c, HUMAN_KEY), data.video(c)[0]) for c in local.clip_ids])
    with tempfile.TemporaryDirectory(prefix="h2r-mode-") as tmp:
        for local, data in filter(None, map(_present, COPY_SPLITS)):
            for crf in (None, *CRFS):
                firsts = [data.video(c)[0] for c in local.clip_ids]
                _report(out, "copy", f"crf {crf} {local.name}" if crf is not None else f"lossless {local.name}",
                        [first_frame_evidence(copy_video(f, crf, Path(tmp)), f) for f in firsts])
    return out


def table(result: dict) -> str:
    lines = ["| population | clips | frame 0 PSNR (dB) min / median / max | coarse PSNR (dB) min / median / max | "
             "leading still frames min / max |", "|---|---|---|---|---|"]
    for kind in ("h2r", "copy"):
        for key, rows in result[kind].items():
            f, c, s = (summary([r[k] for r in rows]) for k in ("frame0_db", "coarse_db", "still"))
            lines.append(f"| {kind}: {key} | {f['n']} | {f['min']:.1f} / {f['median']:.1f} / {f['max']:.1f} | "
                         f"{c['min']:.1f} / {c['median']:.1f} / {c['max']:.1f} | {s['min']:.0f} / {s['max']:.0f} |")
    for kind, pick in (("h2r", max), ("copy", min)):
        rows = [r for rs in result[kind].values() for r in rs]
        if rows:
            lines.append(f"| **{kind}, {'highest' if pick is max else 'lowest'}** | {len(rows)} | "
                         f"{pick(r['frame0_db'] for r in rows):.1f} | {pick(r['coarse_db'] for r in rows):.1f} | "
                         f"{pick(r['still'] for r in rows):.0f} |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--runs", type=Path, default=Path(tempfile.gettempdir()) / "h2r-mode-threshold",
                        help="where the h2r runs go (reused when present)")
    parser.add_argument("--copies-only", action="store_true", help="no model runs: the human videos of the 50-clip "
                        "splits and the re-encoded first-frame copies")
    parser.add_argument("--json", type=Path, help="write the per-clip numbers here")
    args = parser.parse_args()
    result = measure(args.runs, args.copies_only)
    if args.json:
        args.json.write_text(json.dumps(result, indent=1))
    print(table(result))


if __name__ == "__main__":
    main()
