"""``h2r-bench execute``: run predicted robot videos in the H2R-Kitchen-v0 simulation; automatic, sim-only exec SR.

    $ h2r-bench execute --pred runs/sim-h2r_tiny/copy-human-h2r/predictions --split sim-h2r/tiny
    $ h2r-bench execute --pred runs/gt/predictions --split sim-h2r/test --out runs/gt     # adds exec_sr to runs/gt/metrics.json
    $ h2r-bench run --model ground-truth --split sim-h2r/test --out runs/gt --execute      # generate, evaluate, execute
    $ h2r-bench execute --pred preds/ --split sim-epic/seen       # the shipped egocentric-camera estimator
    $ h2r-bench execute --pred preds/ --split sim-h2r/test --estimator mine.safetensors

Each video's gripper trajectory is read by the pose estimator (h2r_bench.policy), the Panda follows it
in the clip's own sim kitchen, and the simulator's success test decides. Writes execute.json (exec_sr
and exec progress with their 95% bootstrap intervals, per-task SR), execute.jsonl (per clip: success,
progress, the controller's pose error) and, when OUT holds a metrics.json / submission.json, adds both to them.
"""

from __future__ import annotations

import argparse
from pathlib import Path


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("execute", help="execute predicted robot videos in simulation (exec SR)",
                                   description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--pred", type=Path, required=True, help="folder of <clip_id>.mp4 predictions")
    parser.add_argument("--split", required=True, help="sim split name (e.g. sim-h2r/test) or path of a sim split root")
    parser.add_argument("--out", type=Path, help="where execute.json goes (default: the --pred folder's parent)")
    parser.add_argument("--limit", type=int, help="only the first N clips of the split (as `run` / `eval --limit`)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_options(parser)
    parser.set_defaults(func=run)


def add_options(parser: argparse.ArgumentParser) -> None:
    """Options shared with `run --execute`."""
    parser.add_argument("--estimator", type=Path,
                        help="pose-estimator safetensors (default: the shipped weights for the split's camera: "
                        "estimator-sim-h2r for the fixed one, estimator-sim-epic for the egocentric one); `labels`: the "
                        "split's ground-truth gripper poses instead of reading the video (calibrates the controller alone; "
                        "written to execute-labels.json, never merged into metrics.json)")
    parser.add_argument("--exec-resample", action="store_true", dest="exec_resample",
                        help="conform predictions of another length, fps or size before executing")


def run(args: argparse.Namespace) -> int:
    from h2r_bench.policy.execute import execute

    from h2r_bench.checks import at_least

    at_least("--limit", args.limit, 1)
    summary = execute(args.pred, args.split, args.out, estimator_path=args.estimator, resample=args.exec_resample,
                      limit=args.limit, seed=getattr(args, "seed", 0), progress=not args.no_progress)
    out = args.out or args.pred.resolve().parent
    update_submission(out, summary)
    print(summary_line(summary))
    extra = " and exec_sr / exec_progress in metrics.json" if summary["merged_into_metrics"] else ""
    print(f"wrote {out}/{', '.join(summary['files'])}{extra}")
    if not summary["merged_into_metrics"] and str(args.estimator) == "labels":
        print("  (--estimator labels: the controller on the recorded poses, not the videos; kept in its own files and "
              "never merged into metrics.json or submission.json)")
    return 0


def update_submission(out: Path, summary: dict) -> bool:
    """After ``execute`` merged exec_sr into ``OUT/metrics.json``: the run's ``OUT/submission.json`` (its leaderboard
    entry) carries the same numbers. The join lives here, in the verb, so that h2r_bench.policy never knows the
    leaderboard's file format."""
    sub_path = Path(out) / "submission.json"
    if not summary.get("merged_into_metrics") or not sub_path.is_file():
        return False
    import json

    from h2r_bench.leaderboard.submission import make_submission, write_submission
    from h2r_bench.results import load_metrics

    previous = json.loads(sub_path.read_text())  # written by this run: its method and I3D features stand
    write_submission(make_submission(load_metrics(out), previous["method"], features=previous["features"]), sub_path)
    return True


def summary_line(summary: dict) -> str:
    """One line: exec SR and progress with their intervals at the metrics' precision (the metrics registry), per task
    SR, the controller's pose error."""
    from h2r_bench.metrics.registry import METRICS

    info, prog = METRICS["exec_sr"], METRICS["exec_progress"]
    agg, done = summary["exec_sr"], summary["exec_progress"]
    tasks = ", ".join(f"{t} {v:.0f}" for t, v in summary["per_task_sr"].items())
    return (f"exec SR (automatic, sim-only) on {summary['split']}: {info.format(agg['value'])}  95% CI "
            f"{info.format_interval(agg['ci95'])}  n={agg['n']}  ({tasks}); exec progress {prog.format(done['value'])} "
            f"{prog.format_interval(done['ci95'])}; controller pose error {100 * summary['pose_error_m']:.2f} cm")
