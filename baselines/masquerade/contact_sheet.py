"""Contact sheets of Masquerade on the embedded tiny splits: rows human | masquerade | masquerade-gt-pose | reference.

    python -m h2r_bench.baselines.masquerade.contact_sheet --out docs/masquerade
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

FRAMES = (6, 16, 26, 36)


def sheet(split: str, clip_index: int, out: Path) -> Path:
    import cv2

    from h2r_bench.baselines.masquerade.pipeline import Pipeline, PipelineConfig
    from h2r_bench.dataset.loader import PairedClipLoader
    from h2r_bench.splits import resolve_split

    root = resolve_split(split).root
    ids = resolve_split(split).clip_ids[clip_index : clip_index + 1]
    batch = next(iter(PairedClipLoader(root, clip_ids=ids, with_labels=True)))
    human, robot = batch.human[0].numpy(), batch.robot[0].numpy()
    task = batch.task[0]  # the calibration's entry for the clip's task, as the models use it
    est = Pipeline(PipelineConfig())(human, batch.calibration[0], task=task)
    gt = Pipeline(PipelineConfig(hands="gt", segment="gt", light="hand"))(human, batch.calibration[0], batch.labels[0],
                                                                          task=task)
    rows = []
    for label, video in (("human", human), ("masquerade", est.video), ("masquerade-gt-pose", gt.video), ("reference", robot)):
        row = np.concatenate([video[t] for t in FRAMES], axis=1).copy()
        cv2.putText(row, label, (6, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.55, (255, 255, 255), 2, cv2.LINE_AA)
        rows.append(row)
    path = out / f"{split.replace('/', '_')}_{ids[0]}.png"
    out.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(path), cv2.resize(np.concatenate(rows, axis=0), None, fx=0.5, fy=0.5, interpolation=cv2.INTER_AREA)[..., ::-1])
    return path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, default=Path("docs/masquerade"))
    args = parser.parse_args()
    for split, index in (("sim-h2r/tiny", 0), ("sim-epic/tiny", 1)):
        print(sheet(split, index, args.out))


if __name__ == "__main__":
    main()
