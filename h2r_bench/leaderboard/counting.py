"""Which clips count for the board's ranking rule: those whose video shows a robot in the clip's own scene.

The rule's keys (exec SR, exec progress, motion similarity) measure what a video *does*; they cannot tell whether it
is a robot in this clip's scene that does it. Another clip's robot video moves the objects of this clip's simulated
scene in one rollout of six, and the pose read of a human hand or of noise still drives the Panda somewhere. So per
clip, from numbers every submission's rows already hold (and the board's verify recomputes):

* **scene**: the video's PSNR against the clip's reference is at least ``SCENE_PSNR_DB``;
* **robot**: the pose estimator finds a gripper in at least ``ROBOT_FRAMES`` of the frames (the read that execution
  follows). Only sim splits have it; on a real split no robot detector is validated (the arm judge is trained on sim
  renders), so there only the scene gate applies.

A clip that fails either counts at its key's worst value (0 for each of the rule's keys): never dropped, so a
method cannot raise its score by failing clips. The thresholds come from the train splits
(``benchmarks/counted_clips.py``): each keeps every video there that should count (the clip's own human video for
the scene, the reference robot video for the robot) and rejects most of the others (docs/metrics.md, "Counted
clips", has the numbers and the gate's known misses). Every measured metric stays as it is; only the rule reads them.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field

SCENE_PSNR_DB = 13.0  # another clip's robot video against the clip's own human video, on the train splits
ROBOT_FRAMES = 0.5  # the share of frames with a gripper found: robot videos against human videos

WHY = {"scene": "not the clip's scene", "robot": "no robot"}


@dataclass(frozen=True)
class Counted:
    """An entry's rule keys over its counted clips, and why the others were not counted."""

    values: dict[str, float | None]
    counted: int
    clips: int
    missed: Counter = field(default_factory=Counter)  # WHY key -> clips

    def summary(self) -> str:
        """``"48 of 50 clips counted (2: no robot)"``."""
        why = ", ".join(f"{n}: {WHY[k]}" for k, n in sorted(self.missed.items()))
        return f"{self.counted} of {self.clips} clips counted" + (f" ({why})" if why else "")


def failed_gate(row: dict, num_frames: int) -> str | None:
    """The first gate clip ``row`` (one per-clip row of a metrics record) fails (``"scene"``, ``"robot"``), or None.
    A gate whose number the row does not hold is not applied (a split that records neither, nothing to test)."""
    psnr = row.get("psnr")
    if psnr is not None and not psnr >= SCENE_PSNR_DB:
        return "scene"
    missing = row.get("no_robot_frames")
    if missing is not None and not (num_frames - missing) >= ROBOT_FRAMES * num_frames:
        return "robot"
    return None


def counted_values(rows: list[dict], keys: tuple[str, ...], num_frames: int) -> Counted:
    """Each of ``keys``' mean over ``rows`` with every clip that fails a gate at the key's worst value; None for a key
    some row lacks (the metric was not computed)."""
    from h2r_bench.metrics.registry import METRICS

    fails = [failed_gate(row, num_frames) for row in rows]
    values: dict[str, float | None] = {}
    for key in keys:
        info = METRICS[key]
        worst = info.lower if info.higher_is_better else info.upper
        column = [row.get(key) for row in rows]
        if not rows or any(v is None or not math.isfinite(v) for v in column):
            values[key] = None
            continue
        values[key] = sum(worst if why else float(v) for v, why in zip(column, fails, strict=True)) / len(rows)
    return Counted(values, sum(why is None for why in fails), len(rows), Counter(w for w in fails if w))
