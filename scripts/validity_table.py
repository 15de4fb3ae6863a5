"""The validity panel of docs/metrics.md: does each metric, and the board's ranking rule, order videos the way the
simulator's physical outcome does?

For each split (default sim-h2r/test and sim-epic/seen) and each mode, the entries are the board's baselines (its
runs under ``runs/board``, made by ``make board``) and broken videos, the *probes*: the ground-truth video
reversed, shuffled, still, frozen halfway, blurred, replaced by noise, black, grey or flashing frames
(``ground-truth --model-arg alter=...``), another clip's robot video and its first frame held still, and
masquerade-gt-pose with its grip targets moved 2, 5, 10 or 20 cm sideways or with a gripper that never closes.
Every set of videos is evaluated and executed once on the sim split (exec SR, exec progress and every metric) and
evaluated again on the split's **real-format view**: the same clips as mp4 files and task text only (no masks, no
robot state), through `h2r-bench data convert folders`, which is all a real H&R or EPIC split holds.

Reported per split and mode, over the clips every entry has (the probes use the first ``--clips``):

* per metric, Kendall's tau-b between the entries' order by the metric and their order by exec progress, and the
  AUROC of the per-clip metric for per-clip exec success (all entries' clips pooled; FVD has no per-clip value);
* the same tau for the board's own rule (``h2r_bench.leaderboard.table``: the exact code that ranks the board);
* PASS / FAIL lines: every broken video below masquerade and masquerade-gt-pose under the board's rule, the rule's
  tau >= 0.8 on sim splits and >= 0.7 on the views, FVD never the only key.

    .venv/bin/python scripts/validity_table.py                                  # both splits, both modes
    .venv/bin/python scripts/validity_table.py --split sim-h2r/test --clips 24 --markdown runs/validity/panel.md
    .venv/bin/python scripts/validity_table.py --make-only                      # make what is missing, no tables

Missing runs are made first (the commands are printed); reruns reuse every folder that holds its metrics.json, and
the evaluator's and the simulator's content caches make a second evaluation of the same videos cheap.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

H2R = [sys.executable, "-m", "h2r_bench.cli"]
MODES = ("h2r", "hi2r")
SPLITS = ("sim-h2r/test", "sim-epic/seen")


@dataclass(frozen=True)
class Row:
    """One set of videos: how it is made, the modes whose tables it enters, whether it is a broken video."""

    label: str
    kind: str  # "board" (a board run), "run" (a probe made by `h2r-bench run`), "other-clip" (made from ground truth)
    model: str
    modes: tuple[str, ...]
    args: tuple[str, ...] = ()
    broken: bool = False  # a probe: must rank below every real method
    oracle: bool = False
    board_mode: str | None = None  # the board run's mode (board rows)
    dose: float | None = None  # graded probes (grip target moved by this many cm)
    notes: dict = field(default_factory=dict, compare=False)


def rows() -> list[Row]:
    board = [
        Row("ground-truth (oracle)", "board", "ground-truth", MODES, oracle=True, board_mode="h2r"),
        Row("masquerade-gt-pose (privileged)", "board", "masquerade-gt-pose", ("h2r",), board_mode="h2r"),
        Row("masquerade-gt-pose (privileged)", "board", "masquerade-gt-pose", ("hi2r",), board_mode="hi2r"),
        Row("masquerade", "board", "masquerade", ("h2r",), board_mode="h2r"),
        Row("masquerade", "board", "masquerade", ("hi2r",), board_mode="hi2r"),
        Row("copy-human", "board", "copy-human", ("h2r",), board_mode="h2r"),
        Row("tiny mitty", "board", "mitty", ("h2r",), board_mode="h2r"),
        Row("tiny mitty", "board", "mitty", ("hi2r",), board_mode="hi2r"),
        Row("first-frame", "board", "first-frame", ("hi2r",), board_mode="hi2r"),
    ]
    from h2r_bench.probes import PROBES

    probes = [Row(f"ground-truth {name} (probe)", "run", "ground-truth", MODES, ("--model-arg", f"alter={name}"),
                  broken=name != "blur") for name in PROBES]
    probes += [Row("another clip's robot video (probe)", "other-clip", "ground-truth", MODES, ("video",), broken=True),
               Row("another clip's first frame, still (probe)", "other-clip", "ground-truth", MODES, ("still",),
                   broken=True)]
    probes += [Row(f"masquerade-gt-pose, grip {cm} cm off (probe)", "run", "masquerade-gt-pose", MODES,
                   ("--model-arg", f"shift_cm={cm}"), dose=float(cm)) for cm in (2, 5, 10, 20)]
    probes += [Row("masquerade-gt-pose, gripper never closes (probe)", "run", "masquerade-gt-pose", MODES,
                   ("--model-arg", "never_close=true"), broken=True)]
    return board + probes


def slug(text: str) -> str:
    return "".join(c if c.isalnum() else "-" for c in text.lower()).strip("-").replace("--", "-")


def run_cmd(cmd: list[str]) -> None:
    print("running:", " ".join(["h2r-bench", *cmd[3:]]), flush=True)
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)


# --- making the entries ---------------------------------------------------------------------------------------------


def folder_of(row: Row, split: str, runs: Path, board: Path) -> Path:
    if row.kind == "board":
        return board / f"{row.model}__{split.replace('/', '__')}__{row.board_mode}"
    return runs / split.replace("/", "__") / slug(row.label)


STAMP = "evaluated.json"  # the digest of the code that scored a probe (evaluator, metrics, simulator)


def evaluated_with() -> str:
    from h2r_bench.codehash import code_digest
    from h2r_bench.leaderboard.regenerate import EVALUATE_CODE

    return code_digest(*EVALUATE_CODE)


def scored_by_today(stamp: Path) -> bool:
    """``stamp`` (a probe's or a view's ``STAMP``) names today's evaluation code."""
    return stamp.is_file() and json.loads(stamp.read_text()).get("code") == evaluated_with()


def stamp_today(stamp: Path) -> None:
    stamp.write_text(json.dumps({"code": evaluated_with()}))


def make(row: Row, split: str, folder: Path, clips: int, board: Path) -> None:
    """Generate, evaluate and execute ``row`` on ``split`` into ``folder`` unless it is there; a probe scored by
    other code than today's is scored again (its videos stand)."""
    done = (folder / "metrics.json").is_file() and (folder / "execute.json").is_file()
    if row.kind == "board":  # the board's own runs are `make board`'s: never made twice
        if not done:
            raise SystemExit(f"{folder}: the board's run of {row.model} ({row.board_mode}) on {split} is missing or "
                             "not executed; make it with `make board` (or pass --board to the folder that holds it)")
        return
    if done and scored_by_today(folder / STAMP):
        return
    if row.kind == "run":
        again = ["--resume"] if (folder / "run.json").is_file() else []
        run_cmd([*H2R, "run", "--model", row.model, "--split", split, "--mode", "h2r", "--out", str(folder),
                 "--limit", str(clips), "--execute", "--no-progress", *again, *row.args])
    else:
        make_other_clip(row, split, folder, clips, board)
        run_cmd([*H2R, "eval", "--pred", str(folder / "predictions"), "--split", split, "--out", str(folder),
                 "--limit", str(clips), "--name", slug(row.label), "--no-progress", "--force", "--execute"])
    (folder / "view" / "metrics.json").unlink(missing_ok=True)  # scored again below, by the same code
    stamp_today(folder / STAMP)


def make_other_clip(row: Row, split: str, folder: Path, clips: int, board: Path) -> None:
    """Another clip's reference robot video (or its frame 0 held), for each of the first ``clips`` clips."""
    from h2r_bench.dataset.loader import PairedClipDataset
    from h2r_bench.predictions import write_prediction
    from h2r_bench.probes import alter, other_clip
    from h2r_bench.splits import resolve_split

    local = resolve_split(split)
    dataset = PairedClipDataset(local.root)
    ids = local.clip_ids[:clips]
    tasks = [dataset.clip(c).task for c in ids]
    pairing = other_clip(ids, tasks)
    pred = folder / "predictions"
    for cid in ids:
        if (pred / f"{cid}.mp4").is_file():
            continue
        video = dataset.video(pairing[cid])
        write_prediction(pred, cid, alter(video, "still") if row.args == ("still",) else video)
    (folder / "pairing.json").write_text(json.dumps(pairing, indent=1))


def make_view(split: str, runs: Path) -> Path:
    """The real-format view of ``split``: its human and robot videos as mp4 with task captions, converted by
    `h2r-bench data convert folders` (no masks, no robot state, no extras); clip ids equal the split's."""
    from h2r_bench.dataset.loader import PairedClipDataset
    from h2r_bench.dataset.layout import HUMAN_KEY
    from h2r_bench.splits import resolve_split
    from h2r_bench.video import write_video

    local = resolve_split(split)
    prefix = local.clip_ids[0].rsplit("-", 1)[0]  # sim-h2r-test-000000: folder "sim-h2r-test", stems "000000"
    view = runs / "views" / prefix
    if (view / "h2r_bench" / "manifest.json").is_file():
        return view
    src = runs / "views" / f"{prefix}.src"
    dataset = PairedClipDataset(local.root)
    for cid in local.clip_ids:
        stem = cid.rsplit("-", 1)[1]
        clip = dataset.clip(cid)
        if not (src / "robot" / f"{stem}.mp4").is_file():
            write_video(src / "human" / f"{stem}.mp4", dataset.video(cid, key=HUMAN_KEY), fps=8)
            (src / "robot").mkdir(parents=True, exist_ok=True)
            (src / "robot" / f"{stem}.txt").write_text(clip.task)
            write_video(src / "robot" / f"{stem}.mp4", clip.robot, fps=8)
    run_cmd([*H2R, "data", "convert", "folders", "--human", str(src / "human"), "--robot", str(src / "robot"),
             "--out", str(view)])
    shutil.rmtree(src)
    return view


def make_view_eval(row: Row, folder: Path, view: Path, clips: int | None) -> Path:
    """The same videos scored against the real-format view (no execution: a real split has no simulator)."""
    out = folder / "view"
    if not ((out / "metrics.json").is_file() and scored_by_today(out / STAMP)):
        limit = ["--limit", str(clips)] if clips else []
        run_cmd([*H2R, "eval", "--pred", str(folder / "predictions"), "--split", str(view), "--out", str(out),
                 "--name", slug(row.label), "--no-progress", "--force", *limit])
        stamp_today(out / STAMP)
    return out


# --- the panel ------------------------------------------------------------------------------------------------------


# Candidate combinations, per clip, measured beside the registry's metrics (name -> (label, function of a row))
DERIVED = {
    "motion_x_embodiment": ("Motion sim. x Embodiment", lambda r: r["motion_similarity"] * r["embodiment"] / 100.0),
    "motion_x_robot_frames": ("Motion sim. x frames with a robot",
                              lambda r: r["motion_similarity"] * (1.0 - r["no_robot_frames"] / 41.0)
                              if r.get("no_robot_frames") is not None else None),
}


# Candidate ranking rules measured beside the board's (label -> keys over the counted clips), per kind of table: a
# rule is changed in ``h2r_bench.leaderboard.table`` only on the panel's evidence (docs/metrics.md).
CANDIDATE_RULES = {
    False: {"rule + motion sim.": ("exec_sr", "exec_progress", "motion_similarity"),
            "progress, then SR": ("exec_progress", "exec_sr")},
    True: {},
}


def per_clip(folder: Path) -> dict[str, dict]:
    rows = {r["clip_id"]: r for r in json.loads((folder / "metrics.json").read_text())["per_clip"]}
    for row in rows.values():
        for name, (_, fn) in DERIVED.items():
            try:
                row[name] = fn(row)
            except (KeyError, TypeError):
                row[name] = None
    return rows


def info(name: str):
    """The registry's MetricInfo of ``name``, or a stand-in for a derived candidate (higher is better, 3 decimals)."""
    from h2r_bench.metrics.registry import METRICS, MetricInfo

    if name in METRICS:
        return METRICS[name]
    return MetricInfo(name, DERIVED[name][0], True, "", 0.0, 1.0, 3, "clip", "motion", "candidate")


def features(folder: Path) -> dict[str, np.ndarray]:
    from h2r_bench.leaderboard.features import decode_features

    sub = json.loads((folder / "submission.json").read_text())
    ids = [r["clip_id"] for r in sub["metrics"]["per_clip"]]
    feats, _ = decode_features(sub["features"], len(ids), "features")
    return dict(zip(ids, feats, strict=True))


def kendall(x: list[float], y: list[float]) -> float:
    from scipy.stats import kendalltau

    tau = kendalltau(x, y, variant="b").statistic
    return float(tau) if np.isfinite(tau) else float("nan")


def auroc(scores: np.ndarray, labels: np.ndarray) -> float:
    """P(score of a success > score of a failure), ties counted half (Mann-Whitney U / (n1 n0))."""
    from scipy.stats import rankdata

    pos, neg = int(labels.sum()), int((~labels).sum())
    if not pos or not neg:
        return float("nan")
    ranks = rankdata(scores)
    return float((ranks[labels].sum() - pos * (pos + 1) / 2) / (pos * neg))


def entry_values(rows_by_clip: dict[str, dict], ids: list[str], names: list[str]) -> dict[str, float | None]:
    out = {}
    for name in names:
        vals = [rows_by_clip[c].get(name) for c in ids]
        out[name] = float(np.mean(vals)) if all(v is not None for v in vals) else None
    return out


def panel(split: str, mode: str, entries: list[tuple[Row, Path]], view: bool) -> dict:
    """Tau and AUROC of every metric and of the board's rule, for one split, one mode, sim or view."""
    from h2r_bench.leaderboard.counting import counted_values
    from h2r_bench.leaderboard.table import RULE_KEYS, Cell, Entry, rank_entries, rank_keys
    from h2r_bench.metrics.frechet import fvd_report
    from h2r_bench.metrics.registry import METRICS
    from h2r_bench.protocol import PROTOCOL

    sim = [(row, per_clip(folder)) for row, folder in entries]
    scored = [(row, per_clip(folder / "view") if view else rows_, folder) for (row, rows_), (_, folder)
              in zip(sim, entries, strict=True)]
    ids = sorted(set.intersection(*(set(r) for _, r, _ in scored)))
    progress = {row.label: float(np.mean([s[c]["exec_progress"] for c in ids])) for row, s in sim}
    success = {row.label: np.array([s[c]["exec_sr"] == 100.0 for c in ids]) for row, s in sim}
    names = [n for n in [*METRICS, *DERIVED] if (n in DERIVED or (METRICS[n].per_clip and METRICS[n].group not in
                                                                    ("execution", "study")))
             and all(r[ids[0]].get(n) is not None for _, r, _ in scored)]
    names = [n for n in names if n not in ("arm_similarity", "clip_similarity", "dreamsim_similarity", "human_score")]
    table: dict[str, dict] = {}
    real = None
    for row, rows_, folder in scored:
        values = entry_values(rows_, ids, names)
        fake = features(folder / "view" if view else folder)
        if real is None:
            real = reference_features(folder / "view" if view else folder, ids)
        values["fvd"] = fvd_report(real, np.stack([fake[c] for c in ids]), num_bootstrap=0).value
        exec_rows = next(r for rr, r in sim if rr is row)  # execution is always the sim split's
        values["exec_sr"] = float(np.mean([exec_rows[c]["exec_sr"] for c in ids]))
        values["exec_progress"] = progress[row.label]
        table[row.label] = values
    ranked = [(row, v) for row, v in zip((r for r, _, _ in scored), table.values(), strict=True) if not row.oracle]
    metric_names = ["exec_sr", *names, "fvd"]
    taus, aurocs = {}, {}
    prog = [progress[row.label] for row, _ in ranked]
    for name in metric_names:
        sign = 1.0 if info(name).higher_is_better else -1.0
        taus[name] = kendall([sign * v[name] for _, v in ranked], prog)
        if name != "fvd" and name != "exec_sr":
            pooled = np.concatenate([sign * np.array([r[c][name] for c in ids]) for row, r, _ in scored if not row.oracle])
            labels = np.concatenate([success[row.label] for row, _, _ in scored if not row.oracle])
            aurocs[name] = auroc(pooled, labels)
    # the board's own rule on these numbers (view: the split has no simulator, so no exec columns)
    board_entries, counted = [], {}
    by_label = {row.label: (rows_, exec_rows) for (row, rows_, _), (_, exec_rows) in zip(scored, sim, strict=True)}
    for row, values in ranked:
        cells = {n: Cell(None) for n in METRICS}
        for n, v in values.items():
            if n in METRICS and not (view and METRICS[n].group == "execution"):
                cells[n] = Cell(v)
        rows_, exec_rows = by_label[row.label]
        clip_rows = [{**rows_[c], **({} if view else {k: exec_rows[c][k] for k in ("exec_sr", "exec_progress")})}
                     for c in ids]
        counted[row.label] = counted_values(clip_rows, tuple(k for k in RULE_KEYS if cells[k].value is not None),
                                            PROTOCOL.num_frames)
        board_entries.append(Entry(row.label, None, False, mode, split if not view else f"{split} (view)", "",
                                   len(ids), cells, "", counted=counted[row.label]))
    keys = rank_keys(board_entries, simulated=not view)
    order = rank_entries(board_entries, keys, simulated=not view)
    rank_of = {e.method: e.rank for e in order}
    taus["board rule"] = kendall([-rank_of[row.label] for row, _ in ranked], prog)
    candidates = {}
    for label, cand in CANDIDATE_RULES[view].items():
        if cand != keys:
            cand_rank = {e.method: e.rank for e in rank_entries(board_entries, cand, simulated=not view)}
            taus[label] = kendall([-cand_rank[row.label] for row, _ in ranked], prog)
            candidates[label] = cand_rank
    return {"split": split, "mode": mode, "view": view, "clips": len(ids), "table": table, "tau": taus,
            "auroc": aurocs, "keys": keys, "rank": rank_of, "candidates": candidates,
            "counted": {k: c.counted for k, c in counted.items()},
            "rows": [row for row, _ in ranked],
            "oracle": [row for row, _, _ in scored if row.oracle]}


def reference_features(folder: Path, ids: list[str]) -> np.ndarray:
    from h2r_bench.evaluate import default_cache_dir
    from h2r_bench.metrics.feature_cache import FeatureCache

    m = json.loads((folder / "metrics.json").read_text())
    return FeatureCache(default_cache_dir()).load(m["manifest_hash"].replace(":", "-"), ids)


def region_check(split: str, clips: int) -> dict:
    """How well the mask-free embodiment box (where the robot and human videos differ) holds the reference robot's
    mask box, on the sim split's masks: the share of the robot mask's pixels inside it and the boxes' IoU, over the
    embodiment scorer's sampled frames of the first ``clips`` clips (frames whose robot mask is empty are skipped)."""
    from h2r_bench.dataset.layout import HUMAN_KEY, load_extras
    from h2r_bench.dataset.loader import PairedClipDataset
    from h2r_bench.metrics.arm_judge import difference_masks, mask_box
    from h2r_bench.metrics.embodiment import sample_frames
    from h2r_bench.splits import resolve_split

    local = resolve_split(split)
    dataset = PairedClipDataset(local.root)
    inside, ious = [], []
    for cid in local.clip_ids[:clips]:
        robot, human = dataset.video(cid), dataset.video(cid, key=HUMAN_KEY)
        masks = load_extras(local.root, cid, keys=("robot_mask",))["robot_mask"]
        region = difference_masks(robot, human)
        for t in sample_frames(len(robot)):
            a, b = mask_box(masks[t]), mask_box(region[t])
            if a is None:
                continue
            if b is None:
                inside.append(0.0)
                ious.append(0.0)
                continue
            ys, xs = np.nonzero(masks[t])
            inside.append(float(np.mean((xs >= b[0]) & (xs < b[2]) & (ys >= b[1]) & (ys < b[3]))))
            ix = max(0, min(a[2], b[2]) - max(a[0], b[0])) * max(0, min(a[3], b[3]) - max(a[1], b[1]))
            union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - ix
            ious.append(ix / union)
    return {"split": split, "frames": len(inside), "robot_inside": float(np.mean(inside)), "iou": float(np.mean(ious)),
            "all_inside": float(np.mean(np.array(inside) > 0.99))}


def real_methods(result: dict) -> list[str]:
    """The labels of the board's masquerade rows: the real methods every broken video must rank below."""
    return [r.label for r in result["rows"] if r.model in ("masquerade", "masquerade-gt-pose") and r.kind == "board"]


def not_below(result: dict, rank: dict[str, int]) -> dict[str, list[str]]:
    """Per broken video, the real methods (``real_methods``) it does not rank below under ``rank``."""
    return {row.label: [m for m in real_methods(result) if rank[row.label] <= rank[m]]
            for row in result["rows"] if row.broken}


def checks(result: dict) -> list[tuple[bool, str]]:
    where = f"{result['split']}{' (view)' if result['view'] else ''} {result['mode']}"
    rank, out = result["rank"], []
    methods = real_methods(result)
    for label, worse in not_below(result, rank).items():
        out.append((not worse, f"{where}: {label} ranks below {', '.join(methods)}"
                    + (f" (not below {', '.join(worse)})" if worse else "")))
    need = 0.7 if result["view"] else 0.8
    tau = result["tau"]["board rule"]
    out.append((tau >= need, f"{where}: the board's rule agrees with exec progress, tau {tau:.2f} >= {need}"))
    out.append((result["keys"] != ("fvd",), f"{where}: FVD is not the only ranking key ({', '.join(result['keys'])})"))
    doses = sorted((r for r in result["rows"] if r.dose is not None), key=lambda r: r.dose)
    mgp = next((r for r in result["rows"] if r.model == "masquerade-gt-pose" and r.kind == "board"), None)
    if mgp is not None:
        for r in doses:
            out.append((rank[r.label] > rank[mgp.label], f"{where}: {r.label} ranks below {mgp.label}"))
    return out


def markdown(result: dict) -> str:
    cols = list(next(iter(result["table"].values())))
    head = "| videos | rank | counted | " + " | ".join(info(c).header for c in cols) + " |"
    lines = [f"#### {result['split']}{' — real-format view' if result['view'] else ''}, {result['mode']} "
             f"({result['clips']} clips; ranked by {', then '.join(info(k).label for k in result['keys'])}, over the "
             "counted clips)", "", head, "|---|---:|---:|" + "---:|" * len(cols)]
    order = sorted(result["table"], key=lambda lab: result["rank"].get(lab, 0))
    for label in order:
        v = result["table"][label]
        lines.append(f"| {label} | {result['rank'].get(label, '–')} | {result['counted'].get(label, '–')} | "
                     + " | ".join(info(c).format(v.get(c)) for c in cols) + " |")
    rules = {"board rule", *result["candidates"]}
    lines += ["", "| | " + " | ".join(c if c in rules else info(c).label for c in result["tau"]) + " |",
              "|---|" + "---:|" * len(result["tau"]),
              "| Kendall tau with exec progress | " + " | ".join(f"{t:.2f}" for t in result["tau"].values()) + " |",
              "| AUROC for exec success (per clip) | " + " | ".join(
                  f"{result['auroc'][c]:.2f}" if c in result["auroc"] else "–" for c in result["tau"]) + " |", ""]
    for label, rank in result["candidates"].items():
        below = not_below(result, rank)
        keys = ", ".join(info(k).label for k in CANDIDATE_RULES[result["view"]][label])
        passed = sum(not w for w in below.values())
        lines.append(f"Candidate rule *{label}* ({keys}): tau {result['tau'][label]:.2f}; {passed} of {len(below)} "
                     "broken videos below every masquerade row.")
    lines += [""] if result["candidates"] else []
    return "\n".join(lines)


def write_agreement(results: list[dict], board: Path, clips: int) -> Path:
    """``BOARD/rule-agreement.json``: per kind of split (sim; real-format views), the rule and its Kendall tau with
    exec progress per split and mode, the number of entries, how it was measured. A split measured now replaces its
    own lines; another split's stay while they are of the same rule, probe size and evaluation code (a panel run on
    one split at a time)."""
    from h2r_bench import safejson
    from h2r_bench.atomic import write_json_atomic
    from h2r_bench.leaderboard.table import AGREEMENT_FILE

    path = board / AGREEMENT_FILE
    try:
        before = safejson.load_path(path) if path.is_file() else {}
    except safejson.JSONProblems as err:
        before = err
    if not isinstance(before, dict):  # unreadable: written afresh, and said so
        print(f"{path}: not a JSON object ({before}); written afresh with this run's lines only", file=sys.stderr)
        before = {}
    out: dict = {"command": "scripts/validity_table.py --write-agreement leaderboard", "clips_of_each_probe": clips,
                 "evaluate_code": evaluated_with()}
    same_panel = all(before.get(k) == out[k] for k in ("clips_of_each_probe", "evaluate_code"))
    for kind, view in (("sim", False), ("real", True)):
        mine = [r for r in results if r["view"] == view]
        old = before.get(kind) or {}
        if not mine:  # not measured now (--no-view): what was measured by the same code stays
            if old and same_panel:
                out[kind] = old
            continue
        keys, entries = list(mine[0]["keys"]), len(mine[0]["rows"])
        same = same_panel and old.get("keys") == keys and old.get("entries") == entries
        tau = dict(old.get("tau") or {}) if same else {}
        tau.update({f"{r['split']} {r['mode']}": round(r["tau"]["board rule"], 3) for r in mine})
        out[kind] = {"keys": keys, "entries": entries, "tau": tau}
    return write_json_atomic(path, out)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--split", action="append", help=f"a sim split (repeatable; default {', '.join(SPLITS)})")
    parser.add_argument("--clips", type=int, default=24, help="clips of each probe (the first N of the split)")
    parser.add_argument("--runs", type=Path, default=Path("runs/validity"), help="where the probes are made")
    parser.add_argument("--board", type=Path, default=Path("runs/board"), help="the board's runs (`make board`)")
    parser.add_argument("--make-only", action="store_true", help="make what is missing, print no tables")
    parser.add_argument("--probes-only", action="store_true", help="with --make-only: the probes, not the board's rows")
    parser.add_argument("--no-view", action="store_true", help="skip the real-format views")
    parser.add_argument("--markdown", type=Path, help="also write the tables and checks to this file")
    parser.add_argument("--write-agreement", type=Path, metavar="BOARD",
                        help="write each rule's measured tau into BOARD/rule-agreement.json (the board prints it)")
    args = parser.parse_args()
    results, all_checks = [], []
    for split in args.split or SPLITS:
        made = []
        for row in sorted(rows(), key=lambda r: r.kind == "board"):  # the probes first: the board's runs may still come
            folder = folder_of(row, split, args.runs, args.board)
            if row.kind == "board" and args.probes_only:
                continue
            make(row, split, folder, args.clips, args.board)
            made.append((row, folder))
        made.sort(key=lambda rf: [r.label for r in rows()].index(rf[0].label))  # the table's order
        view = None if args.no_view else make_view(split, args.runs)
        if view is not None:
            for row, folder in made:
                # a board row's folder is scored whole (eval refuses predictions beyond --limit)
                make_view_eval(row, folder, view, None if row.kind == "board" else args.clips)
        if args.make_only:
            continue
        for mode in MODES:
            entries = [(row, folder) for row, folder in made if mode in row.modes]
            for on_view in (False, True) if view is not None else (False,):
                result = panel(split, mode, entries, on_view)
                results.append(result)
                all_checks += checks(result)
    if args.make_only:
        return 0
    text = "\n".join(markdown(r) for r in results)
    if not args.no_view:
        text += "\nThe mask-free embodiment box against the robot's mask box (the sim masks):\n\n"
        for split in args.split or SPLITS:
            r = region_check(split, 50)
            text += (f"- {split}: over {r['frames']} sampled frames, {100 * r['robot_inside']:.1f}% of the robot mask's "
                     f"pixels fall inside the box ({100 * r['all_inside']:.0f}% of frames hold all of it); box IoU "
                     f"{r['iou']:.2f} (the box also holds the hand the robot replaces)\n")
        for split in args.split or SPLITS:
            for mode in MODES:
                sim = next(r for r in results if r["split"] == split and r["mode"] == mode and not r["view"])
                view = next(r for r in results if r["split"] == split and r["mode"] == mode and r["view"])
                labels = list(sim["table"])
                tau = kendall([sim["table"][lab]["embodiment"] for lab in labels],
                              [view["table"][lab]["embodiment"] for lab in labels])
                text += (f"- {split} {mode}: the entries' embodiment on the view (mask-free boxes) against on the sim "
                         f"split (mask boxes): Kendall tau {tau:.2f}\n")
    text += "\n" + "\n".join(f"- {'PASS' if ok else 'FAIL'}: {what}" for ok, what in all_checks) + "\n"
    print(text)
    if args.write_agreement:
        write_agreement(results, args.write_agreement, args.clips)
    if args.markdown:
        args.markdown.parent.mkdir(parents=True, exist_ok=True)
        args.markdown.write_text(text)
    return 0 if all(ok for ok, _ in all_checks) else 1


if __name__ == "__main__":
    sys.exit(main())
