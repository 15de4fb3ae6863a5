"""What a lossy upload does to the numbers: the board's prediction videos re-encoded with H.264 at CRF 18 and 23.

Predictions are written losslessly (about 5 MB a clip, 2.5 GB for a 500-clip split); a submitter may prefer to
upload H.264 (yuv420p, ``-preset medium``) instead. For each of the board's runs named (default: ground-truth,
masquerade-gt-pose and copy-human on sim-h2r/test), the first ``--clips`` predictions are re-encoded at each CRF,
then evaluated and executed exactly as the board does, and every number is set beside the lossless one, with the
files' sizes.

    .venv/bin/python benchmarks/lossy_upload.py --clips 24                # writes runs/lossy/<entry>/crf<N>/...
    .venv/bin/python benchmarks/lossy_upload.py --entry copy-human__sim-h2r__test__h2r --crf 18 23 28
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from fractions import Fraction
from pathlib import Path

H2R = [sys.executable, "-m", "h2r_bench.cli"]
ENTRIES = ("ground-truth__sim-h2r__test__h2r", "masquerade-gt-pose__sim-h2r__test__h2r", "copy-human__sim-h2r__test__h2r")
COLUMNS = ("exec_sr", "exec_progress", "trajectory_error_cm", "motion_similarity", "fvd", "psnr", "ssim", "embodiment")


def encode(frames, path: Path, crf: int) -> None:
    """libx264, yuv420p, preset medium: what a researcher's own upload script would write."""
    import av

    path.parent.mkdir(parents=True, exist_ok=True)
    with av.open(str(path), mode="w") as container:
        stream = container.add_stream("libx264", rate=Fraction(8))
        stream.width, stream.height, stream.pix_fmt = frames.shape[2], frames.shape[1], "yuv420p"
        stream.options = {"crf": str(crf), "preset": "medium"}
        for frame in frames:
            container.mux(stream.encode(av.VideoFrame.from_ndarray(frame, format="rgb24")))
        container.mux(stream.encode())


def make(entry: str, board: Path, out: Path, crf: int | None, clips: int) -> Path:
    """``out/<entry>/<crf or lossless>/`` with predictions, metrics.json and execute.json (made once)."""
    from h2r_bench.predictions import load_prediction, prediction_path
    from h2r_bench.splits import resolve_split

    if not (board / entry / "run.json").is_file():  # not made by `make board` here: run it (model__task__split__mode)
        model, task, part, mode = entry.split("__")
        subprocess.run([*H2R, "run", "--model", model, "--split", f"{task}/{part}", "--mode", mode, "--out",
                        str(board / entry), "--limit", str(clips), "--no-progress"], check=True, stdout=subprocess.DEVNULL)
    record = json.loads((board / entry / "run.json").read_text())
    split = resolve_split(record["split"])
    folder = out / entry / (f"crf{crf}" if crf is not None else "lossless")
    pred = folder / "predictions"
    for cid in split.clip_ids[:clips]:
        target = prediction_path(pred, cid)
        if target.is_file():
            continue
        source = prediction_path(board / entry / "predictions", cid)
        if crf is None:
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_bytes(source.read_bytes())
        else:
            encode(load_prediction(board / entry / "predictions", cid), target, crf)
    if not (folder / "execute.json").is_file():
        subprocess.run([*H2R, "eval", "--pred", str(pred), "--split", split.name, "--mode", record["mode"], "--out",
                        str(folder), "--name", entry.split("__")[0], "--limit", str(clips), "--execute", "--force",
                        "--no-progress"], check=True, stdout=subprocess.DEVNULL)
    return folder


def main() -> int:
    from h2r_bench.metrics.registry import METRICS

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--entry", action="append", help=f"a board run (repeatable; default {', '.join(ENTRIES)})")
    parser.add_argument("--crf", type=int, nargs="+", default=[18, 23])
    parser.add_argument("--clips", type=int, default=24, help="the first N clips of the split")
    parser.add_argument("--board", type=Path, default=Path("runs/board"), help="the board's runs (`make board`)")
    parser.add_argument("--out", type=Path, default=Path("runs/lossy"))
    args = parser.parse_args()
    lines = ["| entry | encoding | MB / clip | " + " | ".join(METRICS[c].header for c in COLUMNS) + " |",
             "|---|---|---:|" + "---:|" * len(COLUMNS)]
    for entry in args.entry or ENTRIES:
        for crf in (None, *args.crf):
            folder = make(entry, args.board, args.out, crf, args.clips)
            agg = json.loads((folder / "metrics.json").read_text())["aggregates"]
            files = list((folder / "predictions").glob("*.mp4"))
            size = sum(p.stat().st_size for p in files) / len(files) / 1e6
            lines.append(f"| {entry.split('__')[0]} | {'lossless' if crf is None else f'H.264 CRF {crf}'} | "
                         f"{size:.2f} | " + " | ".join(METRICS[c].format((agg.get(c) or {}).get("value"))
                                                     for c in COLUMNS) + " |")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
