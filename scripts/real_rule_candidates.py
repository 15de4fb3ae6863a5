"""Candidate rules for splits without a simulator, against exec progress on the validity panel's entries.

The real-split rule (motion similarity over the counted clips) agrees with exec progress at Kendall tau 0.52-0.62 on
the panel (docs/metrics.md); the target is 0.7. This script measures variants of the flow comparison that a real
split allows (its human and robot videos only), on the panel's own entries and clips (``scripts/validity_table.py``
must have made them), each over the counted clips' scene gate:

* ``motion``: motion similarity as the evaluator computes it (whole frame, each flow field minus its median vector:
  the camera's motion, which dominates an egocentric clip; the metric does this itself since 2026-12-22);
* ``region``: the same over the cells of the robot's region only (the mask-free box: where the reference robot video
  differs from the clip's human video, frames t and t + 1, grown by a cell), the camera's motion taken away first.

(Before the metric removed the camera's motion itself this script measured it as a candidate: docs/metrics.md has
that table.)

    OMP_NUM_THREADS=1 .venv/bin/python scripts/real_rule_candidates.py            # both panel splits, ~15 min
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))


def region_cells(robot: np.ndarray, human: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
    """``(T - 1, h, w)`` bool: the flow cells inside frame t's or t + 1's robot-region box, grown by one cell."""
    from h2r_bench.metrics.arm_judge import difference_masks, mask_box
    from h2r_bench.metrics.motion import CELL, SCALE

    boxes = [mask_box(m) for m in difference_masks(robot, human)]
    out = np.zeros(shape[:3], bool)
    size = SCALE * CELL
    for t in range(shape[0]):
        for box in (boxes[t], boxes[t + 1]):
            if box is not None:
                x0, y0, x1, y1 = box
                out[t, max(0, y0 // size - 1): y1 // size + 2, max(0, x0 // size - 1): x1 // size + 2] = True
    return out


def similarity(gen: np.ndarray, ref: np.ndarray, cells: np.ndarray | None = None) -> float:
    """The evaluator's motion similarity, over ``cells`` only when given (a cell outside them moves in neither)."""
    from h2r_bench.metrics.motion import motion_similarity

    if cells is None:
        return motion_similarity(gen, ref)
    return motion_similarity(gen * cells[..., None], ref * cells[..., None])


def candidates(gen: np.ndarray, ref: np.ndarray, cells: np.ndarray) -> dict[str, float]:
    from h2r_bench.metrics.motion import without_camera

    return {"motion": similarity(gen, ref), "region": similarity(without_camera(gen), without_camera(ref), cells)}


def measure(split: str, clips: int, runs: Path, board: Path) -> list[str]:
    import validity_table as vt

    from h2r_bench.dataset.layout import HUMAN_KEY
    from h2r_bench.dataset.loader import PairedClipDataset
    from h2r_bench.leaderboard.counting import failed_gate
    from h2r_bench.metrics.motion import clip_flow
    from h2r_bench.predictions import load_prediction
    from h2r_bench.protocol import PROTOCOL
    from h2r_bench.splits import resolve_split

    local = resolve_split(split)
    dataset = PairedClipDataset(local.root)
    ids = sorted(local.clip_ids)[:clips]
    refs = {}
    for cid in ids:
        robot, human = dataset.video(cid), dataset.video(cid, key=HUMAN_KEY)
        flow = clip_flow(robot)
        refs[cid] = (flow, region_cells(robot, human, flow.shape))
    scores: dict[str, dict[str, float]] = {}  # folder -> candidate -> mean over clips
    progress: dict[str, float] = {}
    lines = []
    for mode in vt.MODES:
        entries = [r for r in vt.rows() if mode in r.modes and not r.oracle]
        for row in entries:
            folder = vt.folder_of(row, split, runs, board)
            if str(folder) in scores:
                continue
            rows = {r["clip_id"]: r for r in json.loads((folder / "metrics.json").read_text())["per_clip"]}
            per_clip = []
            for cid in ids:
                values = candidates(clip_flow(load_prediction(folder / "predictions", cid)), *refs[cid])
                counted = failed_gate({"psnr": rows[cid]["psnr"]}, PROTOCOL.num_frames) is None
                per_clip.append({k: v if counted else 0.0 for k, v in values.items()})
            scores[str(folder)] = {k: float(np.mean([p[k] for p in per_clip])) for k in per_clip[0]}
            progress[str(folder)] = float(np.mean([rows[c]["exec_progress"] for c in ids]))
        folders = [str(vt.folder_of(r, split, runs, board)) for r in entries]
        taus = {k: vt.kendall([scores[f][k] for f in folders], [progress[f] for f in folders])
                for k in scores[folders[0]]}
        lines.append(f"{split} {mode} ({len(folders)} entries, {len(ids)} clips): "
                     + ", ".join(f"{k} {t:.3f}" for k, t in taus.items()))
        print(lines[-1], flush=True)
    return lines


def main() -> int:
    import validity_table as vt

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--split", action="append", help=f"a panel split (default {', '.join(vt.SPLITS)})")
    parser.add_argument("--clips", type=int, default=24, help="the panel's clips (the first N of the split)")
    parser.add_argument("--runs", type=Path, default=Path("runs/validity"))
    parser.add_argument("--board", type=Path, default=Path("runs/board"))
    args = parser.parse_args()
    print("Kendall tau with exec progress, each candidate over the scene-gated clips:")
    for split in args.split or vt.SPLITS:
        measure(split, args.clips, args.runs, args.board)
    return 0


if __name__ == "__main__":
    sys.exit(main())
