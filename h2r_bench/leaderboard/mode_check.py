"""What the data can show about a claimed mode: the run record beside the predictions, and the first frames.

A video cannot show which inputs made it. ``h2r`` (human video + text) gives a model no robot frame, ``hi2r``
gives it the reference's first robot frame; a hi2r copy of that frame submitted as h2r is what this catches.
Per clip, :func:`first_frame_evidence` measures frame 0 against the given frame (``frame0_db``), the same on
8 x 8 block means (``coarse_db``: a lossy re-encode's noise averages out, a different picture does not) and
how many leading frames equal frame 0 (``still``). The thresholds come from measurement
(``benchmarks/mode_threshold.py``, numbers in docs/metrics.md, "The mode check").
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

# Measured (docs/metrics.md, "The mode check"): the baselines' h2r first frames reach at most 25.1 dB (28.7 dB on
# blocks) against the given frame, its copies re-encoded at CRF 18-28 at least 36.1 dB (CRF 40: 28.0 dB, but still
# 37.4 dB on blocks). Each threshold sits about 4 dB inside the nearer population.
FRAME0_DB = 32.0
COARSE_DB = 33.0
STILL_DB = 45.0  # a frame this close to frame 0 counts as a repeat of it (reported, not a refusal)
BLOCK = 8


def psnr(a: np.ndarray, b: np.ndarray) -> float:
    """PSNR in dB of two uint8 (or [0, 255] float) images, capped at 100 (equal images)."""
    mse = float(np.mean((np.asarray(a, np.float64) / 255 - np.asarray(b, np.float64) / 255) ** 2))
    return 100.0 if mse <= 1e-10 else min(100.0, 10 * math.log10(1.0 / mse))


def _blocks(frame: np.ndarray) -> np.ndarray:
    h, w = (frame.shape[0] // BLOCK) * BLOCK, (frame.shape[1] // BLOCK) * BLOCK
    f = np.asarray(frame[:h, :w], np.float64)
    return f.reshape(h // BLOCK, BLOCK, w // BLOCK, BLOCK, -1).mean(axis=(1, 3))


def first_frame_evidence(video: np.ndarray, given: np.ndarray) -> dict[str, float]:
    """``frame0_db``, ``coarse_db`` and ``still`` of one generated ``video`` (T, H, W, 3) against the ``given``
    first frame (see the module docstring)."""
    still = 0
    for frame in video[1:]:
        if psnr(frame, video[0]) < STILL_DB:
            break
        still += 1
    return {"frame0_db": psnr(video[0], given), "coarse_db": psnr(_blocks(video[0]), _blocks(given)),
            "still": float(still)}


def copies_given_frame(rows: list[dict[str, float]]) -> str | None:
    """Why these clips' first frames (:func:`first_frame_evidence` rows) are copies of the given frame, or None:
    a clip copies when frame 0 is within ``FRAME0_DB``, or its 8 x 8 block means within ``COARSE_DB``, of it."""
    copied = [r for r in rows if r["frame0_db"] >= FRAME0_DB or r["coarse_db"] >= COARSE_DB]
    if not copied:
        return None
    which = "every generated first frame reproduces" if len(copied) == len(rows) else \
        f"{len(copied)} of {len(rows)} generated first frames reproduce"
    return (f"{which} the reference's first frame (PSNR >= {FRAME0_DB:g} dB, or >= {COARSE_DB:g} dB on {BLOCK} x "
            f"{BLOCK} blocks; the most alike {max(r['frame0_db'] for r in rows):.1f} dB, "
            f"{max(r['coarse_db'] for r in rows):.1f} dB on blocks)")


def load_run_record(pred_dir: Path) -> tuple[dict[str, Any] | None, str | None]:
    """(the run record ``run.json`` beside the predictions, or None; a problem reading it, or None). Read bounded:
    it is the submitter's file."""
    from h2r_bench import safejson

    path = Path(pred_dir).resolve().parent / "run.json"
    if not path.is_file():
        return None, None
    try:
        record = safejson.load_path(path)
    except (safejson.JSONProblems, OSError) as err:
        why = err.problems[0] if isinstance(err, safejson.JSONProblems) else err.strerror
        return None, f"mode: the run record {path} cannot be read: {why}"
    if not isinstance(record, dict):
        return None, f"mode: the run record {path} is not a JSON object"
    return record, None


def mode_evidence(sub: dict[str, Any], pred_dir: Path, split, oracle: bool,
                  run_record: dict[str, Any] | None = None) -> tuple[list[str], list[str]]:
    """(evidence lines, problems) about the claimed mode, from the run record and the first frames: an h2r claim is
    refused when the generated first frames reproduce the given one (:func:`copies_given_frame`)."""
    from h2r_bench.dataset.loader import PairedClipDataset
    from h2r_bench.predictions import load_prediction

    m = sub["metrics"]
    mode = m["mode"]
    evidence: list[str] = []
    problems: list[str] = []
    if run_record is None:
        run_record, problem = load_run_record(pred_dir)
        problems += [problem] if problem else []
    if run_record is not None:
        differs = [k for k in ("mode", "split", "manifest_hash") if run_record.get(k) != m[k]]
        problems += [f"mode: the run record says {k} {str(run_record.get(k))[:80]!r}, the submission {m[k]!r}"
                     for k in differs]
        if not differs:
            evidence.append(f"run record: `h2r-bench run --model {str(run_record.get('model'))[:60]}` in mode "
                            f"{run_record.get('mode')} on {run_record.get('split')} (seed {str(run_record.get('seed'))[:20]})")
    else:
        evidence.append("no run record beside the predictions: the mode is as submitted")
    dataset = PairedClipDataset(split.root)
    rows = [first_frame_evidence(load_prediction(pred_dir, row["clip_id"]), dataset.video(row["clip_id"])[0])
            for row in m["per_clip"]]
    median = float(np.median([r["frame0_db"] for r in rows]))
    if oracle:
        evidence.append(f"oracle: the predictions are the reference videos (median first-frame PSNR {median:.1f} dB); "
                        "the mode is moot")
    elif mode == "h2r":
        why = copies_given_frame(rows)
        if why:
            problems.append(f"mode: claims h2r, but {why}: that is hi2r's input")
        else:
            evidence.append(f"h2r: generated first frames are not copies of the reference's (median PSNR {median:.1f} "
                            f"dB, the most alike {max(r['frame0_db'] for r in rows):.1f} dB; a copy is >= "
                            f"{FRAME0_DB:g} dB, or >= {COARSE_DB:g} dB on {BLOCK} x {BLOCK} blocks; at most "
                            f"{max(r['still'] for r in rows):.0f} frames repeat frame 0)")
    else:
        evidence.append(f"hi2r: the first robot frame is allowed; the data cannot show whether it was used "
                        f"(median first-frame PSNR {median:.1f} dB)")
    return evidence, problems
