"""Execute a folder of predicted robot videos in ``H2R-Kitchen-v0``: per-clip success and progress, ``exec_sr``.

For each clip: the pose estimator reads the predicted video's gripper trajectory; the env is dressed
as that sim clip with the prediction as its plan; step ``k`` sends the trajectory's frame ``k + 1`` as
the target (the dataset's action convention, normalized for the env); after 40 steps the simulator's
success test decides. ``exec_sr`` = 100 x the fraction of clips that succeed, with the percentile
bootstrap interval of ``h2r_bench.metrics.bootstrap``. It is automatic and sim-only: it measures
whether the video shows a gripper motion that solves the task when a Panda follows it, as read by
this estimator and this controller (their ceiling is the ground-truth video's exec SR).

``exec_progress`` (0-100) is the same rollout graded: the task's continuous form of its success test
(``h2r_bench.envs.tasks``, ``Task.graded``: 100 exactly when the test passes, 0 when nothing the task moves
has moved), as RoboArena scores progress rather than pass/fail. Both count a rollout only where the video shows a
robot's motion (``FOLLOW_TOLERANCE_M``, on the read path's acceleration): a gripper jumping back and forth, as in
frames played in a random order, scores 0 whatever the Panda's lag behind it knocked into place.

Output (``OUT``)::

    execute.json     summary: exec_sr and exec_progress (value, ci95, n), per-task SR and progress, estimator,
                     labels (automatic, sim-only)
    execute.jsonl    one row per clip: success and progress (the simulator's test and its graded form), pose_error_m
                     and lag_p90_m (mean and 90th-percentile distance between the grip site read from the video and
                     the one the Panda reached), accel_p90_m (the read path's 90th-percentile acceleration; the
                     rollout counts where it is within FOLLOW_TOLERANCE_M)
    metrics.json     if present (from `run` / `eval`): aggregates.exec_sr / exec_progress and the per-clip columns

With ``--estimator labels`` (the split's recorded poses instead of the video: the controller's own ceiling) the
rows and summary go to ``execute-labels.jsonl`` / ``execute-labels.json`` and nothing is merged: that number
describes the controller, never the video.

The verbs (``h2r-bench execute``, ``run --execute``) then rewrite the run's ``submission.json`` from that
``metrics.json`` (``h2r_bench.cli.execute.update_submission``): this package does not know the leaderboard.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path
from typing import Any

import numpy as np

from h2r_bench.atomic import write_json_atomic, write_text_atomic
from h2r_bench.errors import H2RError

log = logging.getLogger(__name__)
SUMMARY_FILE = "execute.json"
ROWS_FILE = "execute.jsonl"
# `--estimator labels` (the controller's ceiling on the recorded poses): its own files, never merged into metrics.json
LABELS_SUMMARY_FILE = "execute-labels.json"
LABELS_ROWS_FILE = "execute-labels.jsonl"
LABEL = ("automatic, sim-only: simulator success of a Panda following the video's estimated gripper trajectory, "
         "where it could follow it")
# A rollout counts only where the video shows a motion a robot makes: the 90th percentile of the read grip site's
# acceleration (m per frame squared, `rollout.path_acceleration`) within 2 x the largest of the train splits' ground-truth
# videos (3.28 cm on sim-epic/train, 2.93 on sim-h2r/train: scripted robot motion; benchmarks/follow_tolerance.py).
# Frames in a random order (7.1 to 17.4 on sim-h2r/test) make the gripper jump back and forth, and the Panda's lag
# behind such a video pushed plates into place: that success is the controller's, not the video's.
FOLLOW_TOLERANCE_M = 0.065


class ExecutionCache:
    """Rollouts already run, keyed by what a rollout depends on: the video's frames, the split version and clip, the
    estimator's weights and the source of the simulator, the controller and the reading (``code_digest``), so a
    result is reused only where running it again must give the same row. ``<cache home>/executions/<key>.json``."""

    CODE = ("h2r_bench.envs", "h2r_bench.policy.rollout", "h2r_bench.policy.estimator", "h2r_bench.policy.kinematics",
            "h2r_bench.policy.grip", "h2r_bench.policy.net", "h2r_bench.policy.reading")  # what a row depends on

    def __init__(self, root: Path, manifest_hash: str, estimator):
        from h2r_bench.codehash import code_digest

        self.root = Path(root)
        self.base = "|".join([manifest_hash, str((estimator.info() or {}).get("sha256")), code_digest(*self.CODE)])

    def key(self, clip_id: str, video: np.ndarray) -> str:
        import hashlib

        from h2r_bench.video import frames_key

        return hashlib.sha256(f"{self.base}|{clip_id}|{frames_key(video)}".encode()).hexdigest()

    def get(self, key: str) -> dict[str, Any] | None:
        from h2r_bench import safejson

        path = self.root / f"{key}.json"
        try:
            row = safejson.load_path(path)
        except (OSError, safejson.JSONProblems):
            return None
        return row if isinstance(row, dict) and {"success", "progress", "accel_p90_m", "clip_id"} <= set(row) else None

    def put(self, key: str, row: dict[str, Any]) -> None:
        write_json_atomic(self.root / f"{key}.json", row)


def default_execution_cache_dir() -> Path:
    from h2r_bench.splits import cache_home

    return cache_home() / "executions"


def summarize(rows: list[dict[str, Any]], estimator_info: dict, split: str, seed: int = 0,
              num_samples: int = 1000) -> dict[str, Any]:
    from h2r_bench.metrics.bootstrap import bootstrap_ci

    tasks = sorted({r["task"] for r in rows})
    values = clip_values(rows)
    per_task = {t: float(np.mean([v for r, v in zip(rows, values["exec_sr"]) if r["task"] == t])) for t in tasks}
    per_task_progress = {t: float(np.mean([v for r, v in zip(rows, values["exec_progress"]) if r["task"] == t]))
                         for t in tasks}
    aggregates = {}
    for name, column in values.items():
        lo, hi = bootstrap_ci(column, num_samples=num_samples, seed=seed)
        aggregates[name] = {"value": float(column.mean()), "ci95": [lo, hi], "n": len(rows)}
    return {"split": split, **aggregates, "per_task_sr": per_task, "per_task_progress": per_task_progress,
            "pose_error_m": float(np.mean([r["pose_error_m"] for r in rows])),
            "not_followed": int(sum(not followed(r) for r in rows)),
            "successes_not_followed": int(sum(r["success"] and not followed(r) for r in rows)), "label": LABEL,
            "automatic": True, "sim_only": True, "estimator": estimator_info,
            "bootstrap": {"num_samples": num_samples, "seed": seed, "level": 0.95, "method": "percentile"}}


def followed(row: dict[str, Any]) -> bool:
    """The rollout follows a robot's motion: the read path's 90th-percentile acceleration is within
    ``FOLLOW_TOLERANCE_M``."""
    return float(row["accel_p90_m"]) <= FOLLOW_TOLERANCE_M


def clip_values(rows: list[dict[str, Any]]) -> dict[str, np.ndarray]:
    """The execution group's per-clip metrics (the registry's ``exec_sr`` 0 / 100 and ``exec_progress`` 0-100) in
    row order: the one place an execution row becomes metric values. A rollout in which the Panda did not follow
    the video (``followed``) scores 0 on both: what it did is the controller's doing, not the video's."""
    return {"exec_sr": np.array([100.0 if r["success"] and followed(r) else 0.0 for r in rows]),
            "exec_progress": np.array([float(r["progress"]) if followed(r) else 0.0 for r in rows])}


def add_execution(result: dict[str, Any], rows: list[dict[str, Any]], summary: dict[str, Any]) -> dict[str, Any]:
    """``result`` (a metrics.json dict, changed in place and returned) with exec SR and exec progress: the per-clip
    columns in its row order, the aggregates with intervals by its own bootstrap settings, the ``execution`` block.
    ``H2RError`` when its split or clips are not the executed ones."""
    from h2r_bench.metrics.bootstrap import bootstrap_ci

    by_id = {r["clip_id"]: r for r in rows}
    if result["split"] != summary["split"] or {r["clip_id"] for r in result["per_clip"]} != set(by_id):
        raise H2RError(f"{result['split']}: the metrics' split/clips differ from the executed ones")
    boot = result.get("bootstrap", {})
    ordered = clip_values([by_id[r["clip_id"]] for r in result["per_clip"]])  # the run's row order and bootstrap
    for name, values in ordered.items():
        lo, hi = bootstrap_ci(values, num_samples=boot.get("num_samples", summary["bootstrap"]["num_samples"]),
                              seed=boot.get("seed", summary["bootstrap"]["seed"]), level=boot.get("level", 0.95))
        result["aggregates"][name] = {"value": float(values.mean()), "ci95": [lo, hi], "n": len(values),
                                      "note": LABEL}
        for row, value in zip(result["per_clip"], values, strict=True):
            row[name] = float(value)
    result["execution"] = {k: summary[k] for k in ("per_task_sr", "per_task_progress", "pose_error_m", "not_followed",
                                                   "successes_not_followed",
                                                   "automatic", "sim_only", "estimator")}
    return result


def merge_into_metrics(out: Path, rows: list[dict[str, Any]], summary: dict[str, Any]) -> bool:
    """Add ``exec_sr`` to ``OUT/metrics.json`` (aggregate + per-clip rows) when it is there and matches."""
    from h2r_bench.results import METRICS_FILE, load_metrics, write_metrics

    if not (out / METRICS_FILE).is_file():
        return False
    try:
        result = add_execution(load_metrics(out), rows, summary)
    except H2RError:
        raise H2RError(f"{out / METRICS_FILE}: its split/clips differ from the executed ones; use another --out") from None
    write_metrics(result, out)  # the run's submission.json follows in the CLI verb (h2r_bench.cli.execute)
    return True


def check_executable(split: str):
    """The local split and its sim spec; an ``EnvOptionError`` if exec SR cannot be measured on it."""
    from h2r_bench.envs.splits import get_split
    from h2r_bench.errors import EnvOptionError
    from h2r_bench.splits import resolve_split

    from h2r_bench.dataset.layout import load_clips

    local = resolve_split(split)
    try:
        spec = get_split(local.name)
    except H2RError:
        spec = None
    if spec is None or any(row.get("meta", {}).get("source") != "sim" for row in load_clips(local.root)):
        raise EnvOptionError(f"--split {split}: exec SR is sim-only and {local.name} is not a sim split "
                             "(H2R-Kitchen-v0 rebuilds sim-h2r/* and sim-epic/* clips only)")
    return local, spec


def prepare(split: str, estimator_path: Path | str | None = None):
    """(local split, sim spec, estimator), checked to fit each other, before anything is run."""
    from h2r_bench.errors import EnvOptionError
    from h2r_bench.policy.estimator import LabelPoses, load_estimator

    local, spec = check_executable(split)
    if str(estimator_path) == "labels":
        estimator = LabelPoses(local.root)
    else:  # without a path: the shipped weights for the split's camera rig
        estimator = load_estimator(estimator_path, camera=spec.camera)
    if estimator.camera not in (spec.camera, "any"):
        raise EnvOptionError(
            f"--split {local.name} uses the {spec.camera} camera but the estimator ({estimator.path}) was trained on "
            f"{estimator.camera}-camera renders; pass the estimator of that rig (leave --estimator out for the shipped "
            f"one) or train one on {local.name.split('/')[0]}/train (`python -m h2r_bench.policy.train`, then `train_grip`)")
    return local, spec, estimator


def check_merge_target(out: Path, pred_dir: Path, clip_ids: list[str]) -> None:
    """Before any work: an ``OUT/metrics.json`` gets exec SR only from the predictions it was computed from, i.e.
    ``OUT/predictions`` (the run and eval layout) or byte-identical copies of them; never another run's videos."""
    from h2r_bench.predictions import prediction_hashes
    from h2r_bench.results import METRICS_FILE

    if not (out / METRICS_FILE).is_file():
        return
    own = out / "predictions"
    if own.is_dir() and own.resolve() == Path(pred_dir).resolve():
        return
    if not own.is_dir():
        raise H2RError(f"--out {out}: its {METRICS_FILE} has no predictions/ beside it, so nothing shows it was computed "
                       f"from {pred_dir}; give the run folder of these predictions, or a new --out")
    try:
        differ = [c for c, h in prediction_hashes(Path(pred_dir), clip_ids).items()
                  if h != prediction_hashes(own, [c])[c]]
    except OSError:
        differ = ["(a prediction of OUT is missing)"]
    if differ:
        raise H2RError(f"--out {out}: its {METRICS_FILE} was computed from {own}, and {len(differ)} of these predictions "
                       f"differ from those ({', '.join(differ[:3])}); exec SR of {pred_dir} would be put on another "
                       "run's numbers: give the run folder of these predictions, or a new --out")


def execute(pred_dir: Path, split: str, out: Path | None = None, *, estimator_path: Path | None = None,
            resample: bool = False, limit: int | None = None, seed: int = 0, progress: bool = True,
            merge: bool = True) -> dict[str, Any]:
    """Execute every prediction of ``pred_dir`` (checked against ``split``); write and return the summary. ``merge``:
    add exec SR and progress to ``OUT/metrics.json`` when it is there (else the summary carries the ``rows``)."""
    from tqdm import tqdm

    from h2r_bench.policy import rollout
    from h2r_bench.policy.estimator import LabelPoses
    from h2r_bench.predictions import check_predictions, load_prediction

    local, _, estimator = prepare(split, estimator_path)
    clip_ids = local.clip_ids[:limit] if limit else local.clip_ids
    check_predictions(Path(pred_dir), clip_ids, resample=resample, split_ids=local.clip_ids)
    from h2r_bench.policy.reading import TrajectoryCache, default_cache_dir

    out = Path(out) if out else Path(pred_dir).resolve().parent
    if merge:
        check_merge_target(out, Path(pred_dir), clip_ids)
    env = None
    cache = TrajectoryCache(default_cache_dir(), estimator) if getattr(estimator, "path", None) else None
    done = ExecutionCache(default_execution_cache_dir(), local.manifest_hash, estimator) if cache else None
    rows, reused = [], 0
    try:
        for cid in tqdm(clip_ids, desc=f"executing on {local.name}", unit="clip", disable=not progress):
            video = load_prediction(Path(pred_dir), cid, resample=resample)
            key = done.key(cid, video) if done else None
            row = done.get(key) if done else None
            if row is None:
                env = env or rollout.make_env(str(local.root))
                estimator.clip_id = cid  # read by LabelPoses only
                row = rollout.execute_clip(env, estimator, str(local.root), cid, video, cache)
                if done:
                    done.put(key, row)
            else:
                reused += 1
            rows.append(row)
    finally:
        if env is not None:
            env.close()
    summary = summarize(rows, estimator.info(), local.name, seed=seed)
    summary["reused_rollouts"] = reused  # rows of these exact frames already run by this code on this machine
    summary["predictions"] = str(pred_dir)
    labels = isinstance(estimator, LabelPoses)
    out.mkdir(parents=True, exist_ok=True)
    write_text_atomic(out / (LABELS_ROWS_FILE if labels else ROWS_FILE), "".join(json.dumps(r) + "\n" for r in rows))
    write_json_atomic(out / (LABELS_SUMMARY_FILE if labels else SUMMARY_FILE), summary)
    # the labels estimator measures the controller on the recorded poses, not the video: never a run's number
    summary["merged_into_metrics"] = False if labels or not merge else merge_into_metrics(out, rows, summary)
    summary["files"] = [LABELS_SUMMARY_FILE, LABELS_ROWS_FILE] if labels else [SUMMARY_FILE, ROWS_FILE]
    if not merge:
        summary["rows"] = rows  # for a caller that adds them itself (`add_execution`), as `eval --execute` does
    return summary
