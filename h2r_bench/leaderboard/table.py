"""The board's table model, read by both renderers (``markdown``, ``page``) and by ``board``.

Columns come from the metrics registry (``h2r_bench.metrics.METRICS``: every metric with ``board``
set, in its order, with its label, direction and precision). Ranking follows the primary metric
(:func:`rank_keys`), stated above each table: by expert SR where a study's scores exist; then by the
split's rule, ``SIM_RULE`` on sim splits (an entry never executed is shown unranked) and ``REAL_RULE``
elsewhere, each chosen by its measured agreement with the simulator's outcome (docs/metrics.md), each
key over the entry's *counted* clips (``counting``: a clip whose video shows no robot, or not the clip's
scene, counts at the key's worst value). A missing value ranks last; equal keys share a rank. Oracles
(recognised from their data by ``validate``) are shown as a ceiling, without a rank.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from h2r_bench.leaderboard.counting import Counted, counted_values
from h2r_bench.metrics.registry import METRICS, board_metrics

# Board columns: (metric name, header, decimals), from the registry.
COLUMNS: tuple[tuple[str, str, int], ...] = tuple((n, METRICS[n].label, METRICS[n].decimals) for n in board_metrics())
MODES: tuple[str, ...] = ("h2r", "hi2r")
# The ranking rules (docs/metrics.md, "The board's ranking rule": chosen by their measured agreement with the
# simulator's physical outcome, scripts/validity_table.py). Expert SR first wherever a study scored an entry.
PRIMARY = "sr"
SIM_RULE = ("exec_sr", "exec_progress")  # sim splits: executed in H2R-Kitchen-v0
REAL_RULE = ("motion_similarity",)  # splits without a simulator (real H&R, EPIC)
RULE_KEYS = tuple(dict.fromkeys(SIM_RULE + REAL_RULE))  # the keys read over the counted clips (``counting``)
NOT_EXECUTED = "not executed"  # a sim entry without exec SR: shown, never ranked below the executed ones
FLOORS = ("trajectory_error_cm", "trajectory_similarity", "gripper_agreement")
EMBODIMENT_SHORT = {"arm_similarity": "arm", "clip_similarity": "CLIP", "dreamsim_similarity": "DreamSim",
                    "human_score": "human"}  # how the Embodiment column names its components


def higher_is_better(name: str) -> bool:
    """Direction of metric ``name``, read from the metrics registry (``h2r_bench.metrics.METRICS``)."""
    return bool(METRICS[name].higher_is_better)


@dataclass(frozen=True)
class Cell:
    value: float | None
    ci95: tuple[float, float] | None = None
    reason: str | None = None
    label: str | None = None  # what the value is made of, e.g. the embodiment components ("arm+CLIP")


@dataclass
class Entry:
    """One submission as the board shows it."""

    method: str
    url: str | None
    baseline: bool
    mode: str
    split: str
    manifest_hash: str
    num_clips: int
    cells: dict[str, Cell]
    source: str
    oracle: bool = False  # recognised from the data (features equal to the reference, PSNR at its cap): a ceiling
    privileged: bool = False  # the model read the split's labels (keypoints, masks): the ceiling of its method
    tier: str = "self-reported"  # or "verified": the board's record of `h2r-bench leaderboard verify` matches it
    self_reported: tuple[str, ...] = ()  # columns of a verified entry that verify did not recompute (exec SR)
    rank: int | None = None  # None for an oracle (shown above the ranked entries) and an unranked entry
    unranked: str | None = None  # why a non-oracle entry has no rank (``NOT_EXECUTED``)
    floors: dict[str, float] = field(default_factory=dict)  # the metric on the reference videos (estimator's error)
    counted: Counted | None = None  # the rule's keys over the counted clips (None: the cells' values rank)
    paper: str | None = None  # the method's optional paper URL, size as its authors state it, and notes
    params: str | None = None
    notes: str | None = None

    @property
    def tags(self) -> list[str]:
        flags = (("baseline", self.baseline), ("oracle", self.oracle), ("privileged", self.privileged))
        partly = self.counted is not None and self.counted.counted < self.counted.clips and not self.oracle
        return ([t for t, on in flags if on] + [self.tier] + [f"{c} self-reported" for c in self.self_reported]
                + ([self.unranked] if self.unranked else []) + ([self.counted.summary()] if partly else []))

    def rule_value(self, name: str) -> float | None:
        """What ``name`` ranks by: its value over the counted clips for a rule key, else the cell's value."""
        if self.counted is not None and name in self.counted.values:
            return self.counted.values[name]
        return self.cells[name].value


@dataclass(frozen=True)
class Gap:
    """One method's unseen-minus-seen difference (the generalization gap the EPIC test splits exist for)."""

    method: str
    mode: str
    values: dict[str, float | None]  # metric -> unseen value - seen value (None where either is missing)


@dataclass
class SplitBoard:
    split: str
    manifest_hash: str
    num_clips: int
    entries: list[Entry] = field(default_factory=list)
    label: str = ""  # the split name, plus the manifest hash when several versions have entries
    rank_by: tuple[str, ...] = ()  # the ranking keys in use (`rank_keys`)
    notes: list[str] = field(default_factory=list)  # what a reader must know about this table's order
    gaps: list[Gap] = field(default_factory=list)  # on an .../unseen split: each method's unseen - seen


def entry_from_submission(sub: dict[str, Any], source: str = "", facts=None) -> Entry:
    """The board's row of a validated submission; ``facts`` (``validate.Facts``) say oracle, tier, baseline and
    privileged (the board's side: the submission's own ``method.baseline`` is never read)."""
    m = sub["metrics"]
    cells = {}
    for name, _, _ in COLUMNS:
        agg = m["aggregates"].get(name)
        if not agg or agg.get("value") is None:
            cells[name] = Cell(None, None, (agg or {}).get("reason") or "not reported")
        else:
            ci = agg.get("ci95")
            label = "+".join(EMBODIMENT_SHORT.get(c, c) for c in agg.get("components") or []) or None
            cells[name] = Cell(float(agg["value"]), (float(ci[0]), float(ci[1])) if ci else None, label=label)
    meth = sub["method"]
    floors = {n: float(m["aggregates"][n]["floor"]["value"]) for n in FLOORS
              if ((m["aggregates"].get(n) or {}).get("floor") or {}).get("value") is not None}
    counted = counted_values(m["per_clip"], RULE_KEYS, int(m["protocol"]["num_frames"]))
    return Entry(meth["name"], meth["url"], bool(facts and facts.baseline), m["mode"], m["split"], m["manifest_hash"],
                 m["num_clips"], cells, source, oracle=bool(facts and facts.oracle),
                 privileged=bool(facts.privileged) if facts else m["model"].get("privileged") is True,
                 tier=facts.tier if facts else "self-reported", floors=floors, counted=counted,
                 paper=meth.get("paper"), params=meth.get("params"), notes=meth.get("notes"))


def rank_keys(entries: list[Entry], simulated: bool) -> tuple[str, ...]:
    """The ranking keys of one table: expert SR where a study scored some ranked entry, then the split's rule
    (``SIM_RULE`` on a simulated split, ``REAL_RULE`` elsewhere)."""
    ranked = [e for e in entries if not e.oracle]
    study = any(e.cells[PRIMARY].value is not None for e in ranked)
    return ((PRIMARY,) if study else ()) + (SIM_RULE if simulated else REAL_RULE)


def sort_key(entry: Entry, keys: tuple[str, ...] = REAL_RULE) -> tuple:
    """Ascending key: better first, missing values last (a rule key over the entry's counted clips)."""
    key: list[Any] = []
    for name in keys:
        v = entry.rule_value(name)
        missing = v is None
        key += [missing, 0.0 if missing else (-v if higher_is_better(name) else v)]
    return tuple(key)


def rank_entries(entries: list[Entry], keys: tuple[str, ...] | None = None, simulated: bool = False) -> list[Entry]:
    """Sort by (mode, oracles first, ranked, rank key, method name) and set ``rank`` within each mode (ties share
    a rank). Oracles get no rank: they are the ceiling the methods are measured against. On a simulated split an
    entry without exec SR gets none either (``unranked`` says why): it was never executed, and ranking it below
    the rows that were would say it failed the task."""
    keys = rank_keys(entries, simulated) if keys is None else keys
    for e in entries:
        e.unranked = NOT_EXECUTED if simulated and not e.oracle and e.cells["exec_sr"].value is None else None
    order = {m: i for i, m in enumerate(MODES)}
    entries = sorted(entries, key=lambda e: (order.get(e.mode, len(order)), e.mode, not e.oracle, e.unranked is not None,
                                             sort_key(e, keys), e.method.lower()))
    prev: Entry | None = None
    pos = 0
    for e in entries:
        if e.oracle or e.unranked:
            e.rank = None
            continue
        pos = 1 if prev is None or prev.mode != e.mode else pos + 1
        tied = prev is not None and prev.mode == e.mode and sort_key(prev, keys) == sort_key(e, keys)
        e.rank = prev.rank if tied else pos
        prev = e
    return entries


def is_simulated(split: str) -> bool:
    """A registered sim split (H2R-Kitchen-v0 executes its clips); unregistered names are not."""
    from h2r_bench.splits import SPLITS

    spec = SPLITS.get(split)
    return bool(spec and spec.simulated)


AGREEMENT_FILE = "rule-agreement.json"  # in the board folder: the validity panel's measured agreement of each rule


def agreement_note(agreement: dict | None, simulated: bool) -> str | None:
    """The measured agreement of the table's rule with the simulator's exec progress, printed above the table
    (``rule-agreement.json``, written by ``scripts/validity_table.py --write-agreement``), or None where unmeasured.
    A record of another rule than the one ranking is an error: the printed number would be about something else."""
    from h2r_bench.errors import H2RError

    kind = "sim" if simulated else "real"
    record = (agreement or {}).get(kind)
    if not record:
        return None
    rule = tuple(record.get("keys") or ())
    if rule != (SIM_RULE if simulated else REAL_RULE):
        raise H2RError(f"{AGREEMENT_FILE}: the {kind} rule measured is {list(rule)}, the board ranks by "
                       f"{list(SIM_RULE if simulated else REAL_RULE)}; run scripts/validity_table.py --write-agreement")
    measured = record.get("tau") or {}
    taus = [float(v) for v in measured.values()]
    if not taus:
        return None
    splits = " and ".join(dict.fromkeys(str(k).rsplit(" ", 1)[0] for k in measured))
    where = f"the real-format views of {splits} (mp4 and task text only)" if not simulated else splits
    spread = f"{min(taus):.2f}" if min(taus) == max(taus) else f"{min(taus):.2f} to {max(taus):.2f}"
    return (f"This rule's order of {record.get('entries', 'the')} entries (baselines and broken videos) agrees with "
            f"the simulator's exec progress at Kendall tau {spread} on {where}, per split and mode "
            "(docs/metrics.md, `scripts/validity_table.py`).")


def rank_board(board: SplitBoard, agreement: dict | None = None) -> SplitBoard:
    """Rank a table by its keys and write the notes its order needs (a key no ranked entry scores above 0, the
    rule's measured agreement with the simulator where ``agreement`` holds it)."""
    simulated = is_simulated(board.split)
    board.rank_by = rank_keys(board.entries, simulated)
    board.entries = rank_entries(board.entries, board.rank_by, simulated)
    board.notes = []
    note = agreement_note(agreement, simulated)
    if note:
        board.notes.append(note)
    for mode in sorted({e.mode for e in board.entries}, key=lambda m: (MODES.index(m) if m in MODES else 9, m)):
        ranked = [e for e in board.entries if e.mode == mode and e.rank is not None]
        unranked = sum(1 for e in board.entries if e.mode == mode and e.unranked)  # a count: names are submitters'
        if unranked:
            board.notes.append(f"{mode}: {unranked} {'entry was' if unranked == 1 else 'entries were'} not executed (no "
                               "exec SR): shown unranked, tagged *not executed*; `h2r-bench leaderboard verify` "
                               "executes an entry.")
        for name in board.rank_by[:-1]:
            values = [e.rule_value(name) for e in ranked if e.rule_value(name) is not None]
            if len(ranked) > 1 and values and all(v == 0 for v in values):
                rest = ", then ".join(METRICS[k].label for k in board.rank_by[board.rank_by.index(name) + 1:])
                board.notes.append(f"{mode}: every ranked entry has {METRICS[name].label} 0, so it orders nothing "
                                   f"here; the order comes from {rest}.")
    floors = board_floors(board.entries)
    if floors:
        shown = ", ".join(f"{METRICS[n].label} {METRICS[n].format(v)}" for n, v in floors.items())
        board.notes.append(f"Floor of the trajectory metrics (the reference videos read by the same pose estimator, "
                           f"from the split's verified oracle entry): {shown}.")
    return board


def generalization_gaps(boards: list[SplitBoard]) -> None:
    """Set ``gaps`` of every ``<task>/unseen`` board that has a ``<task>/seen`` board: per (method, mode) on both,
    unseen minus seen on the unseen board's ranking keys (the paper's seen / unseen kitchens comparison)."""
    by_split = {b.split: b for b in boards}
    for b in boards:
        task, _, part = b.split.partition("/")
        seen = by_split.get(f"{task}/seen")
        if part != "unseen" or seen is None:
            continue
        before = {(e.method, e.mode): e for e in seen.entries}
        b.gaps = []
        for e in b.entries:
            other = before.get((e.method, e.mode))
            if other is None:
                continue
            values = {}
            for name in b.rank_by:
                u, v = e.cells[name].value, other.cells[name].value
                values[name] = None if u is None or v is None else u - v
            b.gaps.append(Gap(e.method, e.mode, values))


def board_floors(entries: list[Entry]) -> dict[str, float]:
    """The floors of one table: the trajectory metrics of its *verified oracle* entry (verify recomputed them from
    the reference videos), each inside its metric's range; {} without one. Never from whichever entry sorts first."""
    oracles = sorted((e for e in entries if e.oracle and e.tier == "verified"), key=lambda e: e.source)
    floors: dict[str, float] = {}
    for e in oracles[:1]:
        for name in FLOORS:
            value, info = e.floors.get(name), METRICS[name]
            if value is not None and math.isfinite(value) and info.lower <= value <= info.upper:
                floors[name] = value
    return floors


def fmt_value(cell: Cell, decimals: int) -> str:
    if cell.value is None or not math.isfinite(cell.value):
        return "n/a"
    text = f"{cell.value:.{decimals}f}"
    return text[1:] if text.startswith("-") and float(text) == 0 else text


def fmt_signed(value: float | None, decimals: int) -> str:
    """``+1.5`` / ``-2.0`` / ``0.0`` / ``n/a``: a difference at a metric's precision."""
    if value is None or not math.isfinite(value):
        return "n/a"
    text = f"{value:+.{decimals}f}"
    return text[1:] if float(text) == 0 else text


def fmt_cell(cell: Cell, decimals: int) -> str:
    """``21.70 [20.90, 22.50]``, ``n/a``, or the bare value when there is no interval."""
    text = fmt_value(cell, decimals)
    if cell.value is not None and cell.ci95 is not None:
        text += f" [{fmt_value(Cell(cell.ci95[0]), decimals)}, {fmt_value(Cell(cell.ci95[1]), decimals)}]"
    if cell.value is not None and cell.label:
        text += f" ({cell.label})"
    return text


def arrow(name: str) -> str:
    return "↑" if higher_is_better(name) else "↓"


COUNTED = ("each over the counted clips: a clip whose video shows no robot, or not the clip's scene, counts 0 "
           "(docs/metrics.md, \"Counted clips\")")


def ranking_rule(keys: tuple[str, ...] | None = None) -> str:
    """The ranking rule in words; with ``keys``, the keys one table uses."""
    if keys is None:
        sim = ", then ".join(METRICS[k].label for k in SIM_RULE)
        real = ", then ".join(METRICS[k].label for k in REAL_RULE)
        return (f"Ranking follows the primary metric: by expert SR where a study's scores exist; then, on sim splits, "
                f"by {sim} (the simulator's physical outcome first; an entry that was not executed is shown unranked); "
                f"on splits without a simulator by {real}, the rule that agrees best with exec progress on the sim "
                f"splits' real-format views (docs/metrics.md); {COUNTED}. Within each split and mode; a missing value "
                "ranks last and equal values share a rank.")
    parts = [f"{METRICS[k].label} ({'higher' if higher_is_better(k) else 'lower'} is better)" for k in keys]
    counted = f", {COUNTED}" if any(k in RULE_KEYS for k in keys) else ""
    return "Ranked by " + ", then ".join(parts) + counted + "."


NOTES = (
    "FVD is the standard recipe (Kinetics-400 I3D logits averaged over time, Fréchet distance over the "
    "split's clips); it is **not comparable** to the single-digit FVDs published in the Mitty paper.",
    "`value [low, high]`: the 95% bootstrap interval over clips (percentile method, settings recorded in "
    "each submission) for every per-clip metric; FVD: a paired bootstrap over clips shifted by its bias "
    "estimate (resampled sets hold duplicate clips, which inflates FVD); SR and preference: expert studies "
    "(`h2r-bench study`, given to `leaderboard build --human-scores`), bootstrap over clips / items.",
    "n/a: the metric was not computed; the submission records why. *oracle*: recognised from the data "
    "(generated I3D features equal to the reference, or PSNR at its cap on every clip): a ceiling, shown unranked. "
    "*privileged*: the model read the split's labels (ground-truth keypoints, masks): the ceiling of its own method.",
    "*verified*: the board's own record (`leaderboard/verified/`, written by `h2r-bench leaderboard verify` and signed "
    "with the maintainers' Ed25519 key, checked against `signing-key.pub`) says every number was recomputed from the "
    "prediction videos whose sha256 it lists, exec SR by executing them (else tagged *exec SR self-reported*), and the "
    "run record's mode checked; nothing inside a submission gives this tier. *baseline* and *privileged* come from the "
    "run record's model in the model registry, as verify saw it; the floor line from the table's verified oracle. *self-reported*: consistent (aggregates, intervals and FVD recomputed from the rows and features), not "
    "recomputed from videos. SR and preference come only from expert-study scores files given to the build, bound to "
    "a verified entry's prediction files by their sha256, never from a submission's own claim or its name.",
    "exec SR is **automatic and sim-only**: the share of clips whose video, read by h2r-bench's pose estimator "
    "and followed by the Panda in H2R-Kitchen-v0, passes the simulator's success test (`h2r-bench execute`; its "
    "ceiling is the ground-truth video's exec SR).",
    "Embodiment: 100 x the mean of the components named beside each value, each comparing crops at the reference "
    "robot's mask boxes: *arm* is h2r-bench's own arm-appearance judge (a small network trained on sim renders of the "
    "Panda and the human hand, shipped with the package; **not** the paper's CLIP or DreamSim component), *CLIP* "
    "and *DreamSim* the paper's components where their weights were available to the evaluation, *human* a study's "
    "embodiment score.",
    "Trajectory metrics (sim splits): the grip site and opening read from the video by the same pose estimator, "
    "against the robot state the simulator recorded: *Traj. error* is the mean distance frame by frame, *Traj. nDTW* "
    "the normalized DTW of the path (timing forgiven), *Gripper agr.* the share of frames whose open/closed state "
    "matches, *No-robot frames* the frames where the estimator finds no gripper (counted, never dropped). "
    "Motion metrics (every split): dense optical flow of the video against the reference's; *Motion sim.* is 1 - "
    "the normalized end-point error where either moves (a still, reversed or shuffled copy scores near 0), *Dyn. "
    "degree* the ratio of the two clips' amounts of motion (a still video 0). Formulas: `docs/metrics.md`.",
)


