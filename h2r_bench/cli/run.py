"""``h2r-bench run``: generate a split with a model, evaluate it, write metrics, submission and pictures.

    $ h2r-bench run --model copy-human                       # embedded tiny split, h2r mode
    $ h2r-bench run --model first-frame --mode hi2r --split sim-epic/tiny
    $ h2r-bench run --model mitty --model-arg steps=20 --model-arg attention=full
    $ h2r-bench run --model ground-truth --split sim-h2r/test --out runs/gt --resume
    $ torchrun --standalone --nproc-per-node 2 -m h2r_bench.cli run --model copy-human   # clips sharded by rank
    $ accelerate launch --multi_gpu --num_processes 8 -m h2r_bench.cli run --model M --device cuda
"""

from __future__ import annotations

import argparse
from pathlib import Path


def register(subparsers: argparse._SubParsersAction) -> None:
    from h2r_bench.splits import DEFAULT_SPLIT

    parser = subparsers.add_parser("run", help="generate a split with a model and evaluate it", description=__doc__,
                                   formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--model", required=True, help="model name (`h2r-bench models` lists them)")
    parser.add_argument("--model-arg", action="append", default=[], metavar="KEY=VALUE", dest="model_args",
                        help="a model option, repeatable (`h2r-bench models` lists each model's); "
                        "recorded in run.json and metrics.json")
    parser.add_argument("--name", help="the method's name on the leaderboard (default: the model's); also names the "
                        "default --out")
    parser.add_argument("--split", default=DEFAULT_SPLIT, help=f"split name or split root (default {DEFAULT_SPLIT})")
    parser.add_argument("--mode", choices=("h2r", "hi2r"),
                        help="h2r: human video + text; hi2r: also the first robot frame (default: h2r if supported)")
    parser.add_argument("--out", type=Path, help="run folder (default runs/<split>/<name>[-<hash>]-<mode>, the hash "
                        "naming the --model-arg values that change the output)")
    parser.add_argument("--limit", type=int, help="only the first N clips of the split (FVD needs 2: n/a with 1)")
    parser.add_argument("--batch-size", type=int, default=1, help="clips per model call (default 1)")
    parser.add_argument("--seed", type=int, default=0, help="seed for generation and the bootstrap (default 0)")
    parser.add_argument("--resume", action="store_true", help="continue an interrupted run in --out, skipping finished clips")
    parser.add_argument("--device", default="cpu", help="torch device for the model and I3D (default cpu)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bars")
    parser.add_argument("--execute", action="store_true",
                        help="also execute the predictions in H2R-Kitchen-v0 (sim splits): exec_sr in metrics.json")
    from h2r_bench.cli.execute import add_options

    add_options(parser)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from h2r_bench.models import parse_model_args
    from h2r_bench.runner import RunConfig
    from h2r_bench.runner import run as run_benchmark

    config = RunConfig(model=args.model, model_args=parse_model_args(args.model_args), name=args.name, split=args.split,
                       mode=args.mode, out=args.out, limit=args.limit, batch_size=args.batch_size, seed=args.seed,
                       resume=args.resume, device=args.device, progress=not args.no_progress)
    if args.execute:  # fail before generating anything
        from h2r_bench.policy.execute import prepare

        prepare(args.split, args.estimator)
    result = run_benchmark(config)
    if result is None:  # not rank 0
        return 0
    out = result["_out"]
    print(summary(result))
    if args.execute:
        from h2r_bench.cli.execute import summary_line, update_submission
        from h2r_bench.policy.execute import execute

        pred = out / "predictions"
        clip_ids = [row["clip_id"] for row in result["per_clip"]]
        done = execute(pred, args.split, out, estimator_path=args.estimator, resample=args.exec_resample,
                       limit=len(clip_ids) if args.limit else None, seed=args.seed, progress=not args.no_progress)
        update_submission(out, done)
        print(summary_line(done))
    print(f"\nwrote {out}/metrics.json, submission.json, preview.mp4, metrics.png and predictions/"
          + (", execute.json" if args.execute else ""))
    return 0


def summary(result: dict) -> str:
    """Aligned lines: each aggregate of the metrics registry with its interval (and floor), at its precision."""
    from h2r_bench.metrics.registry import METRICS

    lines = [f"{result['model']['name']} on {result['split']} ({result['mode']}), {result['num_clips']} clips, "
             f"manifest {result['manifest_hash'][:19]}..."]
    if result["model"].get("weights"):
        lines.append(f"  weights: {result['model']['weights']}")
    shown_reasons: set[str] = set()
    for name, info in METRICS.items():
        agg = result["aggregates"].get(name)
        if not agg:
            continue
        label = f"{name}" + (f" ({info.unit})" if info.unit and info.unit not in name else "")
        if agg.get("value") is None:
            reason = agg.get("reason", "unavailable").split(";")[0]
            lines.append(f"  {label:<24} n/a" + ("" if reason in shown_reasons else f" ({reason})"))
            shown_reasons.add(reason)
            continue
        interval = info.format_interval(agg.get("ci95"))
        line = f"  {label:<24} {info.format(agg['value']):>9}  {('95% CI ' + interval) if interval else ''}"
        floor = agg.get("floor")
        if floor:
            line += f"   floor (reference video) {info.format(floor['value'])}"
        lines.append(line.rstrip())
    if (result["aggregates"].get("fvd") or {}).get("note"):
        lines.append(f"  ({result['aggregates']['fvd']['note']})")
    if result["aggregates"].get("embodiment", {}).get("unavailable"):
        lines.append("  (metrics.json aggregates.embodiment.unavailable says where each missing component's weights go)")
    lines += [line for line in (no_robot_warning(result), counted_line(result)) if line]
    return "\n".join(lines)


def counted_line(result: dict) -> str | None:
    """One line when the board's ranking rule would not count every clip (h2r_bench.leaderboard.counting: no robot,
    or not the clip's scene), so a submitter knows before submitting; else None."""
    from h2r_bench.leaderboard.counting import counted_values
    from h2r_bench.protocol import PROTOCOL

    counted = counted_values(result.get("per_clip") or [], (), PROTOCOL.num_frames)
    if counted.counted == counted.clips:
        return None
    return (f"  COUNTED: {counted.summary()} by the board's ranking rule; the others score 0 on its keys "
            "(docs/metrics.md, \"Counted clips\")")


def no_robot_warning(result: dict) -> str | None:
    """One line when the pose estimator finds no gripper in most frames of the run's videos (the robot the task
    needs is not in them, whatever the appearance metrics say), else None."""
    from h2r_bench.leaderboard.counting import ROBOT_FRAMES
    from h2r_bench.protocol import PROTOCOL

    most_frames = (1 - ROBOT_FRAMES) * PROTOCOL.num_frames  # more frames without a gripper than this: "most"
    agg = result["aggregates"].get("no_robot_frames") or {}
    if agg.get("value") is None or agg["value"] <= most_frames:
        return None
    rows = [r["no_robot_frames"] for r in result["per_clip"] if r.get("no_robot_frames") is not None]
    most = sum(v > most_frames for v in rows)
    return (f"  NO ROBOT: the pose estimator finds no gripper in {agg['value']:.1f} of {PROTOCOL.num_frames} frames "
            f"per clip on average ({most} of {len(rows)} clips mostly without one): these videos do not show the robot "
            "doing the task, whatever the appearance metrics above say")
