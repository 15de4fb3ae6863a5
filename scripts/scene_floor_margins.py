"""Could a per-clip scene floor, relative to the clip's own human video, tell another clip's video from a method's?

For each test split: per clip, the PSNR (against the reference robot video) of the clip's own human video
(copy-human's row), of another clip's robot video (the validity panel's probe) and of each board entry; prints how
close the other clip's video comes to the human video and how far below it each method falls. A floor
``human - margin`` separates them only where the first exceeds the second. Reads what `make board` and
`scripts/validity_table.py` left in their run folders; computes nothing again.

    .venv/bin/python scripts/scene_floor_margins.py
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from h2r_bench.leaderboard.counting import SCENE_PSNR_DB


def psnr_by_clip(metrics: Path) -> dict[str, float]:
    return {row["clip_id"]: row["psnr"] for row in json.loads(metrics.read_text())["per_clip"]}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--board-runs", type=Path, default=Path("runs/board"))
    parser.add_argument("--validity-runs", type=Path, default=Path("runs/validity"))
    parser.add_argument("--splits", nargs="+", default=["sim-h2r__test", "sim-epic__seen"])
    args = parser.parse_args()
    for split in args.splits:
        human = psnr_by_clip(args.board_runs / f"copy-human__{split}__h2r" / "metrics.json")
        other = psnr_by_clip(args.validity_runs / split / "another-clip-s-robot-video-probe" / "metrics.json")
        ids = sorted(other)
        gap = np.array([other[c] - human[c] for c in ids])
        print(f"{split}: {len(ids)} clips; another clip's robot video minus the clip's human video: "
              f"max {gap.max():+.2f} dB")
        for metrics in sorted(args.board_runs.glob(f"*__{split}__*/metrics.json")):
            entry = metrics.parent.name
            if entry.startswith(("copy-human", "ground-truth")):
                continue
            rows = psnr_by_clip(metrics)
            below = np.array([rows[c] - human[c] for c in ids])
            print(f"  {entry:<48} minus the human video: min {below.min():+.2f} dB")
        passing = [c for c in ids if other[c] >= SCENE_PSNR_DB]
        print(f"  clips where another clip's video passes the {SCENE_PSNR_DB} dB scene gate (human / other):",
              ", ".join(f"{c} {human[c]:.2f} / {other[c]:.2f}" for c in passing) or "none")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
