"""The one declaration of every metric: name, direction, range, unit, printing, level and who computes it.

Everything that lists metrics reads :data:`METRICS` (in declaration order, which is the display
order): the evaluator's per-clip columns and aggregates, the printed summary, ``metrics.png``, the
submission schema (generated from here by ``h2r_bench.leaderboard.schema``), ``leaderboard
validate`` / ``verify`` and the board's columns and ranking. Adding a metric is one
:class:`MetricInfo` here plus its maths in the scorer of its group (:data:`GROUPS`).

Levels, i.e. how a split's value is formed from clips:

* ``clip``: one value per clip (a ``per_clip`` row field); the split's value is the mean over clips
  with the seeded percentile-bootstrap interval of :mod:`h2r_bench.metrics.bootstrap`;
* ``set``: a distance between the two sets of clips (FVD), with its own paired bootstrap;
* ``study``: judged by people in an expert study (``h2r-bench study``), never computed by the evaluator.

Importing this module loads no torch and no model.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from h2r_bench.protocol import PROTOCOL

LEVELS = ("clip", "set", "study")


@dataclass(frozen=True)
class Group:
    """Metrics computed together by one scorer (``module:Class``, imported only when an evaluation needs it)."""

    name: str
    scorer: str | None  # None: not computed by the evaluator (study scores, simulator execution)
    recomputed_by_verify: bool  # `leaderboard verify` recomputes it from the prediction videos
    description: str


GROUPS: dict[str, Group] = {g.name: g for g in (
    Group("study", None, False, "expert judgments (`h2r-bench study`), attached from a study scores file"),
    Group("execution", None, False, "the video executed by a Panda in H2R-Kitchen-v0 (`h2r-bench execute`)"),
    Group("trajectory", "h2r_bench.policy.scorer:TrajectoryScorer", True,
          "the gripper trajectory read from the video by the shipped pose estimator vs the recorded robot state "
          "(sim splits)"),
    Group("motion", "h2r_bench.metrics.motion:MotionScorer", True,
          "dense optical flow (OpenCV DIS) of the generated clip vs the reference clip"),
    Group("fvd", None, True, "Kinetics-400 I3D features of both sets of clips (computed by the evaluator itself)"),
    Group("pixel", "h2r_bench.metrics.pixel:PixelScorer", True, "frame-paired pixel comparison with the reference"),
    Group("embodiment", "h2r_bench.metrics.embodiment:EmbodimentScorer", True,
          "appearance of the embodiment compared with the reference robot"),
)}


@dataclass(frozen=True)
class MetricInfo:
    """One metric: identity, direction, range, unit, how it prints, its level and its group."""

    name: str
    label: str  # column header and plot title
    higher_is_better: bool
    unit: str
    lower: float
    upper: float  # math.inf when unbounded
    decimals: int  # values and intervals print with this many decimals
    level: str  # "clip" | "set" | "study" (see the module docstring)
    group: str  # a key of GROUPS
    description: str
    board: bool = True  # a column of the leaderboard
    sim_only: bool = False  # needs a sim split's recorded state (n/a with a reason elsewhere)
    values: tuple[float, ...] = ()  # a per-clip value is one of these (exec SR: 0 or 100), when given
    whole: bool = False  # a per-clip value is a whole number (a count of frames)

    def domain_problem(self, value: float) -> str | None:
        """Why ``value`` cannot be one clip's value of this metric (its range, its values, whole), else None."""
        if not math.isfinite(value):
            return f"{value!r} is not a finite number"
        if value < self.lower:
            return f"{value!r} is below the minimum {self.lower:g}"
        if value > self.upper:
            return f"{value!r} is above the maximum {self.upper:g}"
        if self.values and value not in self.values:
            return f"{value!r} is not one of {', '.join(f'{v:g}' for v in self.values)} (one clip's {self.label})"
        if self.whole and not float(value).is_integer():
            return f"{value!r} is not a whole number (a count of {self.unit})"
        return None

    def __post_init__(self):
        if self.level not in LEVELS:
            raise ValueError(f"{self.name}: level {self.level!r} is not one of {LEVELS}")
        if self.group not in GROUPS:
            raise ValueError(f"{self.name}: group {self.group!r} is not one of {sorted(GROUPS)}")

    @property
    def per_clip(self) -> bool:
        return self.level == "clip"

    @property
    def recomputed_by_verify(self) -> bool:
        return GROUPS[self.group].recomputed_by_verify

    @property
    def header(self) -> str:
        """The label with its direction arrow: ``PSNR ↑``."""
        return f"{self.label} {'↑' if self.higher_is_better else '↓'}"

    def format(self, value: float | None) -> str:
        """``value`` at this metric's precision (``n/a`` for None or a non-finite number)."""
        if value is None or not math.isfinite(value):
            return "n/a"
        text = f"{value:.{self.decimals}f}"
        return "0" + text[2:] if text.startswith("-0") and float(text) == 0 else text  # no "-0.000"

    def format_interval(self, ci) -> str:
        """``[low, high]`` at this metric's precision, or "" without an interval."""
        return "" if not ci else f"[{self.format(ci[0])}, {self.format(ci[1])}]"

    def to_dict(self) -> dict:
        return {"name": self.name, "label": self.label, "higher_is_better": self.higher_is_better, "unit": self.unit,
                "range": [self.lower, None if math.isinf(self.upper) else self.upper], "decimals": self.decimals,
                "level": self.level, "per_clip": self.per_clip, "group": self.group, "sim_only": self.sim_only,
                "description": self.description}


_FRAMES = float(PROTOCOL.num_frames)
_ALL = (
    MetricInfo("sr", "SR", True, "%", 0.0, 100.0, 1, "study", "study",
               "task success rate judged by experts (majority of raters), the paper's primary metric"),
    MetricInfo("preference", "Preference", True, "%", 0.0, 100.0, 1, "study", "study",
               "share of preference-study items where raters chose this method"),
    MetricInfo("exec_sr", "exec SR (auto, sim)", True, "%", 0.0, 100.0, 1, "clip", "execution",
               "automatic, sim-only: 100 if a Panda following the video's estimated gripper trajectory in "
               "H2R-Kitchen-v0 passes the task's success test, else 0 (`h2r-bench execute`)", sim_only=True,
               values=(0.0, 100.0)),
    MetricInfo("exec_progress", "exec progress", True, "%", 0.0, 100.0, 1, "clip", "execution",
               "automatic, sim-only: the same rollout graded, the task's continuous form of its success test "
               "(100 exactly when it passes, 0 when nothing the task moves has moved; docs/metrics.md)", sim_only=True),
    MetricInfo("trajectory_error_cm", "Traj. error (cm)", False, "cm", 0.0, math.inf, 2, "clip", "trajectory",
               "mean distance between the grip site read from the video by the pose estimator and the recorded one, "
               "frame by frame (no time warping)", sim_only=True),
    MetricInfo("trajectory_similarity", "Traj. nDTW", True, "", 0.0, 1.0, 3, "clip", "trajectory",
               "normalized DTW of the read grip-site path against the recorded one: exp(-DTW / (T x 2 cm))",
               sim_only=True),
    MetricInfo("gripper_agreement", "Gripper agr. (%)", True, "%", 0.0, 100.0, 1, "clip", "trajectory",
               "share of frames where a gripper is found and its read open/closed state matches the recorded one",
               sim_only=True),
    MetricInfo("no_robot_frames", "No-robot frames", False, "frames", 0.0, _FRAMES, 1, "clip", "trajectory",
               "frames in which the pose estimator finds no gripper (counted, never dropped)", sim_only=True, whole=True),
    MetricInfo("motion_similarity", "Motion sim.", True, "", 0.0, 1.0, 3, "clip", "motion",
               "1 - Σ‖F_gen - F_ref‖ / Σ(‖F_gen‖ + ‖F_ref‖) over the flow cells where either clip moves, each "
               "flow field less its median cell (the camera's own motion)"),
    MetricInfo("dynamic_degree", "Dyn. degree", True, "", 0.0, 1.0, 3, "clip", "motion",
               "the smaller over the larger of the two clips' mean flow magnitudes (still video 0, reference 1)"),
    MetricInfo("fvd", "FVD", False, "", 0.0, math.inf, 1, "set", "fvd",
               "standard FVD, Kinetics-400 I3D logits, N-1 covariance; split-level, depends on clip count"),
    MetricInfo("psnr", "PSNR", True, "dB", 0.0, 100.0, 2, "clip", "pixel",
               "per-frame PSNR on [0, 1], capped at 100 dB, mean over frames"),
    MetricInfo("ssim", "SSIM", True, "", -1.0, 1.0, 3, "clip", "pixel",
               "per-frame 2-D SSIM (Gaussian 11x11, sigma 1.5), mean over frames"),
    MetricInfo("mse", "MSE", False, "", 0.0, 1.0, 4, "clip", "pixel", "per-frame MSE on [0, 1], mean over frames"),
    MetricInfo("embodiment", "Embodiment", True, "", 0.0, 100.0, 1, "clip", "embodiment",
               "100 x mean of the available embodiment components, each on the embodiment crops (the reference robot's "
               "mask boxes)"),
    MetricInfo("arm_similarity", "Arm judge", True, "", 0.0, 1.0, 3, "clip", "embodiment",
               "(cos + 1) / 2 of h2r-bench's own arm-appearance judge (trained on sim renders; not the paper's CLIP or "
               "DreamSim), frame-paired crops", board=False),
    MetricInfo("clip_similarity", "CLIP sim.", True, "", 0.0, 1.0, 3, "clip", "embodiment",
               "(cos + 1) / 2 of CLIP image embeddings, frame-paired crops", board=False),
    MetricInfo("dreamsim_similarity", "DreamSim sim.", True, "", 0.0, 1.0, 3, "clip", "embodiment",
               "1 - DreamSim distance, frame-paired crops", board=False),
    MetricInfo("human_score", "Human score", True, "", 0.0, 1.0, 3, "clip", "embodiment",
               "human embodiment rating from a score file", board=False),
)

METRICS: dict[str, MetricInfo] = {m.name: m for m in _ALL}
EMBODIMENT_COMPONENTS = ("arm_similarity", "clip_similarity", "dreamsim_similarity", "human_score")


def metrics_of(group: str) -> tuple[str, ...]:
    """Names of the metrics of ``group``, in declaration order (the embodiment score's components included)."""
    return tuple(m.name for m in _ALL if m.group == group)


def per_clip_metrics() -> tuple[str, ...]:
    return tuple(m.name for m in _ALL if m.per_clip)


def board_metrics() -> tuple[str, ...]:
    return tuple(m.name for m in _ALL if m.board)


def markdown_table() -> str:
    """The registry as the Markdown table of docs/metrics.md (a test keeps the two equal)."""
    import math as _math

    lines = ["| metric | label | better | range | unit | level | group | what |", "|---|---|---|---|---|---|---|---|"]
    for m in _ALL:
        upper = "∞" if _math.isinf(m.upper) else f"{m.upper:g}"
        lines.append(f"| `{m.name}` | {m.label} | {'higher' if m.higher_is_better else 'lower'} | [{m.lower:g}, {upper}] | "
                     f"{m.unit or '–'} | {m.level} | {m.group} | {m.description.replace('|', '¦')} |")
    return "\n".join(lines) + "\n"
