"""``h2r-bench synth``: turn human videos into a paired LeRobot split with Masquerade-rendered robots.

    $ h2r-bench synth --human videos/ --camera cam.json --out data/my-paired       # + data/my-paired.qc/
    $ h2r-bench synth --split epic-human/train --out data/epic/train                # a human-only split
    $ h2r-bench synth --split sim-h2r/tiny --gt-pose --out /tmp/sim-synth            # sim labels as hand poses
    $ h2r-bench synth --human videos/ --camera cam.json --out data/my-paired --accept data/my-paired.qc/review.json
    $ torchrun --nproc-per-node 8 -m h2r_bench.cli synth --split S --out ROOT        # ROOT.shard-<r>-of-8 per rank
    $ h2r-bench data merge --out ROOT                      # then: one split at ROOT (+ ROOT.qc/review.json)

The first run writes every clip, a QC contact sheet per clip (human | synthesized) and
``review.json`` (a proposed accept/reject per clip with its reasons) under ``--qc`` (default
``<out>.qc``); edit ``accept`` there, then ``--accept review.json`` writes only the accepted clips:
it replaces the first run's split at ``--out`` (no ``--overwrite`` needed when that is a synth split
holding every accepted clip), writes its own rows to ``<qc>/review.accepted.json`` and never writes
the file given to ``--accept``. ``--out`` may not be or hold an input (the human videos, the source
split, ``cam.json``, the accept list). ``cam.json`` is described in ``h2r_bench/calibration.py``.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("synth", help="human videos -> paired split with rendered robots (Masquerade)",
                                   description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument("--human", type=Path, help="folder of human videos (+ <stem>.txt captions)")
    source.add_argument("--split", help="a split (name or root) whose human videos get robots")
    parser.add_argument("--camera", type=Path, help="cam.json: intrinsics, camera poses, robot bases (default: the "
                        "split's own calibration, else the documented defaults)")
    parser.add_argument("--out", type=Path, required=True, help="output split root")
    parser.add_argument("--qc", type=Path, help="folder for contact sheets and review.json (default <out>.qc)")
    parser.add_argument("--accept", type=Path, help="review.json (or JSON list of ids): write only the accepted clips "
                        "(replaces the first run's split at --out; the file itself is never written)")
    parser.add_argument("--gt-pose", action="store_true", help="use the split's ground-truth hand keypoints and masks")
    parser.add_argument("--limit", type=int, help="only the first N clips")
    parser.add_argument("--name", help="split name recorded in the manifest (default: the --out folder name)")
    parser.add_argument("--overwrite", action="store_true", help="replace an existing split (only once all is written)")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from h2r_bench.baselines.masquerade.pipeline import Pipeline, PipelineConfig
    from h2r_bench.baselines.masquerade.synth import (ACCEPTED_FILE, REVIEW_FILE, folder_sources, load_accept_list,
                                                       split_sources, synthesize, write_review)
    from h2r_bench.calibration import load_camera
    from h2r_bench.dataset.writer import write_paired_dataset
    from h2r_bench.errors import H2RError
    from h2r_bench.dataset.outputs import check_out

    rank, world = int(os.environ.get("RANK", "0")), int(os.environ.get("WORLD_SIZE", "1"))
    out = args.out if world == 1 else args.out.with_name(f"{args.out.name}.shard-{rank}-of-{world}")
    qc = args.qc or out.with_name(out.name + ".qc")
    if args.qc and world > 1:  # one QC folder per rank, or the ranks would overwrite each other's review.json
        qc = args.qc.with_name(f"{args.qc.name}.shard-{rank}-of-{world}")
    camera = load_camera(args.camera) if args.camera else None
    accept = load_accept_list(args.accept) if args.accept else None
    if args.gt_pose and args.human:
        raise H2RError("--gt-pose needs --split (a split with ground-truth hand keypoints and masks)")
    source_root = None
    if args.split:
        from h2r_bench.splits import resolve_split

        source_root = resolve_split(args.split).root
    overwrite = args.overwrite or (accept is not None and _first_run_of(out, accept))
    check_out(out, overwrite=overwrite, inputs=[args.human, source_root, args.camera, args.accept])
    review_file = REVIEW_FILE if accept is None else ACCEPTED_FILE
    if args.accept and (qc / review_file).resolve() == args.accept.resolve():
        raise H2RError(f"--accept {args.accept}: that is where this run writes its QC rows; copy it elsewhere first")
    sources = folder_sources(args.human, camera) if args.human else split_sources(source_root, args.gt_pose, camera)
    config = PipelineConfig(hands="gt", segment="gt") if args.gt_pose else PipelineConfig()
    review: list = []
    name = args.name or out.name
    clips = synthesize(sources, Pipeline(config), qc, review, accept=accept, rank=rank, world_size=world, limit=args.limit)
    write_paired_dataset(out, clips, repo_id=f"h2r-bench/{name}", split=name, source="synth", progress=False,
                         overwrite=overwrite, inputs=[args.human, source_root, args.camera, args.accept],
                         extra_info={"pipeline": vars(config), "accept_list": str(args.accept) if args.accept else None,
                                     "rank": rank, "world_size": world})
    write_review(qc, review, review_file)
    kept = sum(r["accept"] for r in review)
    print(f"wrote {len(review)} clips to {out}; QC sheets and {review_file} in {qc} "
          f"({kept} proposed accept, {len(review) - kept} proposed reject)")
    if world > 1:
        print(f"rank {rank} of {world} done; once every rank is: h2r-bench data merge --out {args.out}")
    return 0


def _first_run_of(out: Path, accept: set[str]) -> bool:
    """``out`` is the synth split a review was made of (so ``--accept`` may replace it without --overwrite)."""
    from h2r_bench.dataset import layout

    if not layout.is_split_root(out):
        return False
    info = layout.load_info(out)
    return info.source == "synth" and accept <= {row["clip_id"] for row in layout.load_clips(out)}
