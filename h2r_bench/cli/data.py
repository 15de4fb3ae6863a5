"""``h2r-bench data``: build splits from sources and inspect them.

    $ h2r-bench data convert h2r --src ~/H2R/data/v1 --out ~/.cache/h2r-bench/data/h2r
    $ h2r-bench data convert folders --human human/ --robot robot/ --first first/ --out my-split
    $ h2r-bench data convert epic --src EPIC_ROOT --annotations EPIC_100_train.csv --out ~/.cache/h2r-bench/data/epic-human
    $ h2r-bench data convert epic --src EPIC_ROOT --annotations EPIC_100_train.csv --fields EPIC_FIELDS/ --out epic-human
    $ h2r-bench data build-sim --split sim-h2r/test --num-clips 50 --out sim-test --seed 0
    $ h2r-bench data merge --out data/epic/train     # data/epic/train.shard-<r>-of-<w> (torchrun synth) -> one split
    $ h2r-bench data info sim-h2r/tiny --verify
    $ h2r-bench data clips sim-h2r/test                      # the clip ids a submission must hold, with their tasks
    $ h2r-bench data clips sim-h2r/test --export inputs/     # + each clip's human video and first robot frame
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("data", help="convert sources, build simulated splits, inspect splits",
                                   description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    verbs = parser.add_subparsers(dest="data_verb", metavar="ACTION", required=True)

    convert = verbs.add_parser("convert", help="convert a source dataset to LeRobot paired clips")
    sources = convert.add_subparsers(dest="source", metavar="SOURCE", required=True)

    h2r = sources.add_parser("h2r", help="H&R HDF5 episodes -> OUT/train and OUT/test",
                             description="Convert <src>/<category>/<task>/episode_N.hdf5 into OUT/train and OUT/test.")
    h2r.add_argument("--src", type=Path, required=True, help="folder holding <category>/<task>/episode_N.hdf5")
    h2r.add_argument("--out", type=Path, required=True, help="output folder; train/ and test/ are written inside")
    h2r.add_argument("--num-test", type=int, default=500, help="clips held out for test, whole episodes (default 500)")
    h2r.add_argument("--seed", type=int, default=0, help="seed of the test episode draw (default 0)")
    h2r.add_argument("--overwrite", action="store_true", help="replace existing splits (only once all is written)")
    h2r.set_defaults(func=_convert_h2r)

    folders = sources.add_parser("folders", help="human/robot video folders paired by file stem -> OUT")
    folders.add_argument("--human", type=Path, required=True, help="folder of human videos")
    folders.add_argument("--robot", type=Path, required=True, help="folder of robot videos (+ <stem>.txt captions)")
    folders.add_argument("--first", type=Path, help="folder of first robot frame images (optional)")
    folders.add_argument("--out", type=Path, required=True, help="output split root")
    folders.add_argument("--name", help="split name recorded in the manifest (default: the --out folder name)")
    folders.add_argument("--overwrite", action="store_true", help="replace an existing split (only once all is written)")
    folders.add_argument("--camera", type=Path, help="cam.json of the human videos (format: h2r_bench/calibration.py)")
    folders.set_defaults(func=_convert_folders)

    epic = sources.add_parser("epic", help="EPIC-KITCHENS-100 segments -> human-only OUT/train, OUT/seen, OUT/unseen",
                              description="Cut EPIC-KITCHENS-100 action segments (PXX/videos/PXX_YY.MP4 + the annotation "
                              "CSV) into human-only protocol clips split by kitchen; `h2r-bench synth --split` adds robots.")
    epic.add_argument("--src", type=Path, required=True, help="EPIC root holding PXX/videos/PXX_YY.MP4")
    epic.add_argument("--annotations", type=Path, required=True, help="EPIC_100_train.csv (or a CSV with its columns)")
    epic.add_argument("--out", type=Path, required=True, help="output folder; train/, seen/ and unseen/ are written inside")
    epic.add_argument("--test-clips", type=int, default=100, help="clips in seen and in unseen each (default 100)")
    epic.add_argument("--seed", type=int, default=0, help="seed of the kitchen and segment draws (default 0)")
    epic.add_argument("--pad", action="store_true", help="centre a clip window on segments shorter than a clip "
                      "instead of skipping them")
    epic.add_argument("--fields", type=Path, help="folder of EPIC-Fields JSONs (<video_id>.json): each clip's camera "
                      "intrinsics and per-frame poses (format: h2r_bench/convert/epic_fields.py); a video without one "
                      "gets the documented default field of view, recorded")
    epic.add_argument("--overwrite", action="store_true", help="replace existing splits (only once all is written)")
    epic.set_defaults(func=_convert_epic)

    sim = verbs.add_parser("build-sim", help="render a simulated paired split with robosuite",
                           description="Render paired human/robot clips in robosuite scenes (deterministic for a seed).")
    sim.add_argument("--split", required=True, help="sim-h2r/{train,test,tiny} or sim-epic/{train,seen,unseen,tiny} "
                     "(the test and tiny splits ship with h2r-bench: build train, or your own with --seed)")
    sim.add_argument("--num-clips", type=int, help="clips to keep (default: the split's registered size)")
    sim.add_argument("--out", type=Path, help="output split root (default: where `h2r-bench splits` expects it; "
                     "required for the splits that ship with h2r-bench, whose rendering is compared with their bytes)")
    sim.add_argument("--seed", type=int, help="base seed (default: the split's own)")
    sim.add_argument("--overwrite", action="store_true", help="replace an existing split (only once all is written)")
    sim.set_defaults(func=_build_sim)

    merge = verbs.add_parser("merge", help="merge the shards ROOT.shard-<r>-of-<w> of a sharded run into one split",
                             description="Check that every shard ROOT.shard-<r>-of-<w> (r = 0..w-1) of one run is present "
                             "and complete, then write them as one split at ROOT (lerobot's aggregate_datasets + the "
                             "h2r-bench sidecar, clips in the sources' order). The shards stay unless --remove-shards.")
    merge.add_argument("--out", type=Path, required=True, help="the ROOT the shards were written for (e.g. synth's --out)")
    merge.add_argument("--name", help="split name recorded in the manifest (default: the --out folder name)")
    merge.add_argument("--qc", type=Path, help="the --qc synth was given (default ROOT.qc): the shards' QC folders "
                       "are merged into it when every rank has one")
    merge.add_argument("--remove-shards", action="store_true", help="delete the shards once the merged split is in place")
    merge.add_argument("--overwrite", action="store_true", help="replace an existing split at ROOT (only once all is written)")
    merge.set_defaults(func=_merge)

    info = verbs.add_parser("info", help="describe a split (registered name or dataset root)")
    info.add_argument("split", help="split name (e.g. sim-h2r/tiny) or path of a split root")
    info.add_argument("--verify", action="store_true", help="check every video's sha256 against the manifest")
    info.add_argument("--json", action="store_true", help="print JSON")
    info.set_defaults(func=_info)

    clips = verbs.add_parser("clips", help="list a split's clip ids and tasks (the <clip_id>.mp4 files to generate)",
                             description="Print one line per clip, `<clip_id>  <task>`, in the split's order: a "
                             "submission holds one <clip_id>.mp4 per line. --export also writes the model inputs.")
    clips.add_argument("split", help="split name (e.g. sim-h2r/test) or path of a split root")
    clips.add_argument("--json", action="store_true", help="one JSON object per line: clip_id, task")
    clips.add_argument("--export", type=Path, metavar="DIR", help="also write DIR/human/<clip_id>.mp4, "
                       "DIR/first_frame/<clip_id>.png and DIR/inputs.json (to generate on another machine)")
    clips.add_argument("--overwrite", action="store_true", help="replace an earlier --export folder")
    clips.set_defaults(func=_clips)


def _convert_h2r(args: argparse.Namespace) -> int:
    from h2r_bench.convert.h2r import convert_h2r

    report = convert_h2r(args.src, args.out, num_test=args.num_test, seed=args.seed, overwrite=args.overwrite)
    print(f"{report.episodes} episodes: {report.train_clips} train clips, {report.test_clips} test clips, "
          f"{len(report.too_short)} episodes too short for a clip, "
          f"{report.dropped_for_leakage} clips dropped (episode split across test/train)")
    for line in report.too_short[:20]:
        print(f"  too short: {line}")
    return 0


def _convert_epic(args: argparse.Namespace) -> int:
    from h2r_bench.convert.epic import convert_epic

    report = convert_epic(args.src, args.annotations, args.out, test_clips=args.test_clips, seed=args.seed, pad=args.pad,
                          overwrite=args.overwrite, fields=args.fields)
    print(f"{report.segments} segments -> " + ", ".join(f"{k} {v} clips ({len(report.kitchens[k])} kitchens)"
                                                       for k, v in report.clips.items())
          + f"; {len(report.skipped_short)} segments skipped (shorter than a clip), {len(report.padded)} padded")
    for line in report.skipped_short[:20]:
        print(f"  skipped: {line}")
    print(f"rule: {report.rule}")
    if args.fields:
        print(f"EPIC-Fields: {len(report.fields_missing)} videos without a JSON (default field of view)"
              f"{': ' + ', '.join(report.fields_missing[:20]) if report.fields_missing else ''}; "
              f"{report.fields_interpolated} frame poses interpolated; {len(report.fields_poses_dropped)} clips "
              "kept only the intrinsics (registered frames too sparse)")
    return 0


def _with_camera(clips, camera):
    for clip in clips:
        clip.meta["calibration"] = camera.to_dict()
        yield clip


def _convert_folders(args: argparse.Namespace) -> int:
    from h2r_bench.convert.folders import folder_clips, plan_pairs
    from h2r_bench.dataset.writer import check_out, write_paired_dataset

    name = args.name or args.out.name
    inputs = [p for p in (args.human, args.robot, args.first) if p is not None]
    check_out(args.out, overwrite=args.overwrite, inputs=inputs)  # before the sources are even listed
    total = len(plan_pairs(args.human, args.robot, args.first, prefix=args.out.name))
    clips = folder_clips(args.human, args.robot, args.first, prefix=args.out.name)
    if args.camera:
        from h2r_bench.calibration import load_camera

        clips = _with_camera(clips, load_camera(args.camera))
    write_paired_dataset(args.out, clips, repo_id=f"h2r-bench/{name}", split=name, source="folders", expected=total,
                         overwrite=args.overwrite, inputs=inputs)
    print(f"wrote {total} clips to {args.out}")
    return 0


def _build_sim(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from h2r_bench.dataset.writer import write_paired_dataset
    from h2r_bench.checks import at_least
    from h2r_bench.dataset.writer import check_out
    from h2r_bench.envs import SIM_SPLITS, generate_clips
    from h2r_bench.errors import ArgumentError, SplitNotFoundError
    from h2r_bench.splits import split_spec

    spec = split_spec(args.split)
    if args.split not in SIM_SPLITS:
        raise SplitNotFoundError(f"{args.split} is not a simulated split; choose one of {', '.join(SIM_SPLITS)}")
    at_least("--num-clips", args.num_clips, 1)
    at_least("--seed", args.seed, 0)
    num = args.num_clips or SIM_SPLITS[args.split].num_clips
    if spec.shipped and args.out is None:
        raise ArgumentError(f"{args.split} ships with h2r-bench (the board's split, {spec.default_root()}): pass --out "
                            "DIR to render it yourself; a full rendering says whether it has the shipped split's bytes")
    out = args.out or spec.default_root()
    check_out(out, overwrite=args.overwrite)  # before any rendering
    counts = {"kept": 0, "dropped": 0}
    bar = tqdm(total=num, desc=f"rendering {args.split}", unit="clip")

    def on_attempt(kept: bool) -> None:
        counts["kept" if kept else "dropped"] += 1
        bar.update(int(kept))
        bar.set_postfix(dropped=counts["dropped"])

    clips = generate_clips(args.split, num_clips=num, seed=args.seed, on_attempt=on_attempt)
    write_paired_dataset(out, clips, repo_id=f"h2r-bench/{args.split.replace('/', '-')}", split=args.split,
                         source="sim", progress=False, overwrite=args.overwrite,
                         extra_info={"seed": args.seed, "attempts": counts})
    bar.close()
    print(f"wrote {counts['kept']} clips to {out} ({counts['dropped']} attempts dropped: robot failed the task)")
    if spec.shipped and args.seed is None and num == SIM_SPLITS[args.split].num_clips:
        print(shipped_comparison(args.split, out))
    return 0


def shipped_comparison(name: str, root: Path) -> str:
    """One line: whether the split at ``root`` (a rendering of the shipped split ``name``) has the shipped bytes."""
    from h2r_bench.splits import resolve_split

    shipped, mine = resolve_split(name), resolve_split(root)
    if mine.manifest_hash == shipped.manifest_hash:
        return f"the same bytes as the shipped {name} (manifest {shipped.manifest_hash[:19]}...)"
    return (f"not the shipped {name}'s bytes (manifest {mine.manifest_hash[:19]}... against "
            f"{shipped.manifest_hash[:19]}...): MuJoCo's contacts differ in the last bits between machines and the "
            "difference grows over a clip; the board evaluates the shipped split, so submit on that one")


def _merge(args: argparse.Namespace) -> int:
    from h2r_bench.dataset.merge import find_shards, merge_shards
    from h2r_bench.dataset.outputs import QC, check_out, staged

    shards = [s.root for s in find_shards(args.out)]
    qc_dirs = [args.qc.with_name(f"{args.qc.name}.{shard.name.rsplit('.', 1)[-1]}") if args.qc
               else shard.with_name(shard.name + ".qc") for shard in shards]
    qc_out = args.qc or args.out.with_name(args.out.name + ".qc")
    with_qc = all((qc / "review.json").is_file() for qc in qc_dirs)  # synth's QC folders: one review for the split
    if with_qc:  # the QC folder goes through the same guard as the split, before anything is written
        check_out(qc_out, overwrite=args.overwrite, inputs=qc_dirs, kind=QC, name="--qc")
    report = merge_shards(args.out, name=args.name, overwrite=args.overwrite, remove_shards=False)
    print(f"merged {len(report.shards)} shards ({report.clips} clips) into {report.root}")
    if with_qc:
        from h2r_bench.baselines.masquerade.synth import merge_reviews
        from h2r_bench.dataset import layout

        ids = [row["clip_id"] for row in layout.load_clips(report.root)]
        with staged(qc_out) as tmp:
            merge_reviews(qc_dirs, tmp, ids)
        print(f"QC sheets and review.json of every shard in {qc_out}")
    if args.remove_shards:
        import shutil

        for path in report.shards:
            shutil.rmtree(path)
        print("shards removed (their .qc folders stay)")
    else:
        print("shards kept (--remove-shards deletes them)")
    return 0


def _info(args: argparse.Namespace) -> int:
    from h2r_bench.dataset import layout
    from h2r_bench.splits import resolve_split

    split = resolve_split(args.split)
    info = layout.load_info(split.root)
    rows = layout.load_clips(split.root)
    tasks = sorted({r["task"] for r in rows})
    summary = {
        "split": split.name, "root": str(split.root), "clips": info.num_clips, "source": info.source,
        "manifest_hash": split.manifest_hash, "protocol": info.protocol, "features": info.features,
        "tasks": tasks, "video_files": len(split.manifest["files"]),
    }
    if args.verify:
        split.verify()
        summary["verified"] = True
    if args.json:
        print(json.dumps(summary, indent=2))
        return 0
    p = info.protocol
    print(f"{split.name}  ({split.root})")
    print(f"  clips: {info.num_clips}   source: {info.source}   protocol: {p['num_frames']} frames @ {p['fps']} FPS, "
          f"{p['width']}x{p['height']}")
    print(f"  manifest: {split.manifest_hash}  ({len(split.manifest['files'])} video files"
          f"{', sha256 verified' if args.verify else ''})")
    print(f"  features: {', '.join(info.features)}")
    print(f"  tasks ({len(tasks)}): {'; '.join(tasks[:8])}{' ...' if len(tasks) > 8 else ''}")
    return 0


def _clips(args: argparse.Namespace) -> int:
    from h2r_bench.dataset.export import clip_rows, export_inputs
    from h2r_bench.splits import resolve_split

    split = resolve_split(args.split)
    rows = clip_rows(split)
    if args.export:  # before the listing, so that a refused folder is the only output
        where = export_inputs(split, args.export, overwrite=args.overwrite)
    for row in rows:
        print(json.dumps(row) if args.json else f"{row['clip_id']}  {row['task']}")
    if args.export:
        print(f"wrote {len(rows)} clips' inputs to {where} (inputs.json lists them)", file=sys.stderr)
    return 0
