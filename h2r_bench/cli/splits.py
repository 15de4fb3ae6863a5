"""``h2r-bench splits``: every registered split, its clip count and whether its data is present.

    $ h2r-bench splits
    $ h2r-bench splits --json
"""

from __future__ import annotations

import argparse
import json


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("splits", help="list the benchmark's tasks and splits", description=__doc__,
                                   formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--json", action="store_true", help="print JSON instead of a table")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from h2r_bench.splits import TASKS, data_home, split_status

    rows = split_status()
    if args.json:
        print(json.dumps(rows, indent=2))
        return 0
    print(f"data home: {data_home()}  (set H2R_BENCH_DATA to move it)\n")
    width = max(len(r["split"]) for r in rows)
    for task, about in TASKS.items():
        print(f"{task}: {about}")
        for r in (r for r in rows if r["split"].startswith(task + "/")):
            state = f"present, {r['clips']} clips" if r["present"] else "not built"
            state += " (human only)" if r.get("human_only") else ""
            print(f"  {r['split']:<{width}}  {r['expected_clips'] or '?':>6} clips  {state:<22} {r['description']}")
        print()
    print("`h2r-bench data info SPLIT` tells where a split is expected and how to build it.")
    return 0
