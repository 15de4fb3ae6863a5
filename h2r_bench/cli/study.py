"""``h2r-bench study``: expert studies of generated videos (task success, preference, embodiment).

    $ h2r-bench study make --runs runs/sim-h2r_test/mitty-hi2r runs/sim-h2r_test/edit-api-hi2r --kind success --out studies/sr
    $ h2r-bench study make --runs a=runs/x b=runs/y --kind preference --out studies/pref --limit 50
    $ xdg-open studies/sr/page/index.html          # publish page/ to the raters; keep key.json private
    $ h2r-bench study score studies/sr answers-ana.json answers-ben.json answers-eve.json --out scores.json
    $ h2r-bench study score studies/sr answers-*.json --consensus agreed.json --out scores.json
    $ h2r-bench eval --pred runs/sim-h2r_test/mitty-hi2r/predictions --split sim-h2r/test --name mitty --mode hi2r --human-scores scores.json
    $ h2r-bench leaderboard build --human-scores scores.json

Kinds: success (the demo beside one generated video: success/failure), preference (the demo and
every method's video, pick the best), embodiment (the reference robot frame beside one generated
video: does the arm match?). `score --out FILE` merges the study into FILE (one file per split).
"""

from __future__ import annotations

import argparse
from pathlib import Path


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("study", help="expert studies: make the raters' page, score their answers",
                                   description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    actions = parser.add_subparsers(dest="action", metavar="ACTION", required=True)
    p = actions.add_parser("make", help="anonymised study page (DIR/page/) and its private key (DIR/key.json)")
    p.add_argument("--runs", nargs="+", required=True, metavar="[LABEL=]RUN",
                   help="run folders (written by `h2r-bench run`) on one split; LABEL defaults to the run's --name, else its model")
    p.add_argument("--kind", required=True, choices=("success", "preference", "embodiment"))
    p.add_argument("--out", type=Path, required=True, help="new study folder")
    p.add_argument("--limit", type=int, help="only the first N clips of the split")
    p.add_argument("--seed", type=int, default=0, help="seed of the item order (default 0)")
    p.add_argument("--split", help="split name or root, if not where the runs' run.json says")
    p.add_argument("--allow-oracle", action="store_true",
                   help="accept a run of an oracle (ground-truth: the reference video) as a candidate, e.g. as a ceiling")
    p.set_defaults(func=run_make)

    p = actions.add_parser("score", help="score raters' answers; write/merge the human-scores file")
    p.add_argument("folder", type=Path, metavar="DIR", help="the study folder (with key.json)")
    p.add_argument("answers", nargs="+", type=Path, metavar="ANSWERS", help="answers files exported by the page")
    p.add_argument("--out", type=Path, help="human-scores file to write or merge into (default DIR/scores.json)")
    p.add_argument("--consensus", type=Path, help="JSON {item: choice} agreed after discussing the disagreements")
    p.add_argument("--allow-incomplete", action="store_true", help="accept raters who left items unanswered")
    p.set_defaults(func=run_score)


def run_make(args: argparse.Namespace) -> int:
    from h2r_bench.study.make import make_study

    public = make_study(args.runs, args.kind, args.out, limit=args.limit, seed=args.seed, split_override=args.split,
                        allow_oracle=args.allow_oracle)
    print(f"{public['study']}: {len(public['items'])} {args.kind} items")
    print(f"publish {args.out / 'page'}/ (open index.html); keep {args.out / 'key.json'} private")
    return 0


def run_score(args: argparse.Namespace) -> int:
    from h2r_bench.study.score import score_study
    from h2r_bench.study.scores import merge_scores

    scored = score_study(args.folder, args.answers, consensus=args.consensus, allow_incomplete=args.allow_incomplete)
    out = args.out or args.folder / "scores.json"
    merge_scores(scored, out)
    print(summary(scored))
    print(f"\nwrote {out}")
    return 0


def summary(scored: dict) -> str:
    """The study's numbers, each at its metric's precision (the metrics registry), and the raters' agreement."""
    from h2r_bench.metrics.registry import METRICS

    s = scored["study"]
    lines = [f"{s['study']} ({s['kind']}): {len(s['raters'])} raters, {s['num_items']} items"]
    for label, m in scored["methods"].items():
        for name, metric in (("sr", "sr"), ("preference", "preference"), ("human_score_mean", "human_score")):
            if name in m:
                a, info = m[name], METRICS[metric]
                lines.append(f"  {label:<20} {name:<16} {info.format(a['value'])}  95% CI "
                             f"{info.format_interval(a['ci95'])}  n={a['n']}")
    ag = s.get("agreement")
    if ag:
        fk = "n/a" if ag["fleiss_kappa"] is None else f"{ag['fleiss_kappa']:.3f}"
        lines.append(f"  agreement: Fleiss' kappa {fk}, Randolph's kappa {ag['randolph_kappa']:.3f}, "
                     f"raw {ag['raw_agreement']:.3f}, unanimous {ag['unanimous']:.0%} of {ag['items']} items")
    else:
        lines.append(f"  agreement: n/a ({s.get('agreement_reason')})")
    if s.get("disagreements"):
        lines.append(f"  {len(s['disagreements'])} item(s) for the consensus round: "
                     + ", ".join(d["item"] for d in s["disagreements"][:20]))
    return "\n".join(lines)
