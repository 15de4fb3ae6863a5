"""Do this machine's CPU kernels read videos as the machine that made the board did?

Reads every reference video of a sim split with the shipped pose estimator (a fresh cache: nothing reused) in this
process, as it is, and counts the clips whose trajectory error and nDTW differ from the board's ground-truth record
(``leaderboard/submissions/ground-truth__<split>__h2r.json``: the same videos, read where the board was made).
Run it as below, under each kernel setting to compare (docs/metrics.md, "Reproducibility across machines"); it
prints the kernels that ran (``h2r_bench.kernels.cpu_kernels``). It does not pin anything itself.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/kernel_reads.py                                   # as it comes
    ATEN_CPU_CAPABILITY=avx2 OMP_NUM_THREADS=1 .venv/bin/python benchmarks/kernel_reads.py          # torch pinned
    ATEN_CPU_CAPABILITY=avx2 NPY_DISABLE_CPU_FEATURES="AVX512F AVX512CD AVX512_SKX AVX512_CLX AVX512_CNL AVX512_ICL" \\
        OMP_NUM_THREADS=1 .venv/bin/python benchmarks/kernel_reads.py                               # both
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path


def main() -> int:
    from h2r_bench.dataset.loader import PairedClipDataset
    from h2r_bench.kernels import cpu_kernels
    from h2r_bench.policy.scorer import TrajectoryScorer
    from h2r_bench.splits import resolve_split

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--split", default="sim-epic/seen")
    parser.add_argument("--board", type=Path, default=Path("leaderboard"))
    args = parser.parse_args()
    split = resolve_split(args.split)
    entry = args.board / "submissions" / f"ground-truth__{args.split.replace('/', '__')}__h2r.json"
    try:
        board = {row["clip_id"]: row for row in json.loads(entry.read_text())["metrics"]["per_clip"]}
    except (OSError, ValueError, KeyError, TypeError) as err:
        raise SystemExit(f"{entry}: not a board entry with per-clip metrics ({type(err).__name__}: {err})") from err
    dataset = PairedClipDataset(split.root)
    with tempfile.TemporaryDirectory() as cache:
        scorer = TrajectoryScorer(split, cache_dir=Path(cache))
        if scorer.status():
            raise SystemExit(scorer.status())
        differ = {"trajectory_error_cm": 0, "trajectory_similarity": 0}
        for clip_id in dataset.clip_ids:
            ref = dataset.video(clip_id)
            read = scorer.score(clip_id, ref, ref)
            for name in differ:
                differ[name] += read[name] != board[clip_id][name]
    print(f"{args.split}, kernels {cpu_kernels()}: of {len(dataset.clip_ids)} clips, read otherwise than {entry}: "
          f"trajectory error {differ['trajectory_error_cm']}, nDTW {differ['trajectory_similarity']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
