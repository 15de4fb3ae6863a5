"""The metric validity table of docs/metrics.md: every metric side by side for real methods and broken videos.

Rows are runs (``h2r-bench run`` folders holding metrics.json, with exec SR where ``--execute`` ran). Missing
runs are made first with the commands printed beside the table: the board's own entries
(``runs/board/<model>__<task>__<split>__<mode>``, from ``make board``) are reused when present, and the three
probes are the ground-truth video altered on purpose (``--model ground-truth --model-arg alter=reversed |
shuffled | still``). The checks issue 18 asks of the table are printed under it, each PASS or FAIL.

    .venv/bin/python scripts/validity_table.py                       # sim-h2r/test, both modes
    .venv/bin/python scripts/validity_table.py --split sim-h2r/tiny --runs runs/validity-tiny
    .venv/bin/python scripts/validity_table.py --split sim-epic/seen --board-only   # the board's rows only
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

H2R = [sys.executable, "-m", "h2r_bench.cli"]
ROWS = (  # label, model, mode, extra arguments
    ("ground-truth", "ground-truth", "h2r", []),
    ("masquerade-gt-pose (privileged)", "masquerade-gt-pose", "h2r", []),
    ("masquerade", "masquerade", "h2r", []),
    ("copy-human", "copy-human", "h2r", []),
    ("tiny mitty", "mitty", "h2r", []),
    ("first-frame", "first-frame", "hi2r", []),
    ("tiny mitty", "mitty", "hi2r", []),
    ("ground-truth reversed (probe)", "ground-truth", "h2r", ["--model-arg", "alter=reversed"]),
    ("ground-truth shuffled (probe)", "ground-truth", "h2r", ["--model-arg", "alter=shuffled"]),
    ("ground-truth still, frame 0 (probe)", "ground-truth", "h2r", ["--model-arg", "alter=still"]),
)
COLUMNS = ("exec_sr", "trajectory_error_cm", "trajectory_similarity", "gripper_agreement", "no_robot_frames",
           "motion_similarity", "dynamic_degree", "fvd", "psnr", "ssim", "mse", "embodiment")


def run_folder(runs: Path, board: Path, split: str, model: str, mode: str, extra: list[str]) -> Path:
    name = f"{model}__{split.replace('/', '__')}__{mode}"
    if not extra and (board / name / "metrics.json").is_file():
        return board / name
    tag = "-".join(a.split("=")[-1] for a in extra if "=" in a)
    return runs / (name + (f"__{tag}" if tag else ""))


def make(folder: Path, split: str, model: str, mode: str, extra: list[str]) -> list[str]:
    # the probes are not executed (exec SR "–"): their trajectory error already says where the robot is not
    cmd = [*H2R, "run", "--model", model, "--split", split, "--mode", mode, "--out", str(folder),
           *([] if extra else ["--execute"]), "--no-progress", *extra]
    if not (folder / "metrics.json").is_file():
        print("running:", " ".join(cmd[2:]), flush=True)
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    return cmd


def table(split: str, runs: Path, board: Path, board_only: bool = False) -> tuple[str, dict]:
    from h2r_bench.metrics import METRICS

    lines = ["| videos | mode | " + " | ".join(METRICS[c].header for c in COLUMNS) + " |",
             "|---|---|" + "---:|" * len(COLUMNS)]
    values, commands = {}, []
    for label, model, mode, extra in ROWS:
        folder = run_folder(runs, board, split, model, mode, extra)
        if board_only and not (folder / "metrics.json").is_file():
            continue
        commands.append(" ".join(["h2r-bench", *make(folder, split, model, mode, extra)[3:]]))
        agg = json.loads((folder / "metrics.json").read_text())["aggregates"]
        values[(label, mode)] = {c: (agg.get(c) or {}).get("value") for c in COLUMNS}
        lines.append(f"| {label} | {mode} | " + " | ".join(METRICS[c].format(values[(label, mode)][c]) for c in COLUMNS)
                     + " |")
    return "\n".join(lines) + "\n\nMade with:\n\n```bash\n" + "\n".join(commands) + "\n```\n", values


def checks(values: dict) -> list[tuple[bool, str]]:
    from h2r_bench.metrics import METRICS

    gt = values[("ground-truth", "h2r")]
    out = []
    emb = {k[0]: v["embodiment"] for k, v in values.items() if k[1] == "h2r"}
    if {"masquerade-gt-pose (privileged)", "copy-human"} <= set(emb):
        mgp_e, human_e = emb["masquerade-gt-pose (privileged)"], emb["copy-human"]
        out.append((gt["embodiment"] >= mgp_e > human_e, f"embodiment: ground-truth {gt['embodiment']:.1f} >= "
                    f"masquerade-gt-pose {mgp_e:.1f} > copy-human {human_e:.1f}"))
    if ("masquerade-gt-pose (privileged)", "h2r") not in values or ("first-frame", "hi2r") not in values:
        return out  # --board-only on a split without those rows: the embodiment check only
    for c in ("trajectory_error_cm", "trajectory_similarity", "gripper_agreement", "no_robot_frames",
              "motion_similarity", "dynamic_degree"):
        better = METRICS[c].higher_is_better
        others = [v[c] for k, v in values.items() if k != ("ground-truth", "h2r") and v[c] is not None]
        best = all((gt[c] >= o) if better else (gt[c] <= o) for o in others)
        out.append((best, f"ground-truth best on {c}"))
    mgp = values[("masquerade-gt-pose (privileged)", "h2r")]
    for label in ("first-frame", "ground-truth still, frame 0 (probe)", "ground-truth reversed (probe)",
                  "ground-truth shuffled (probe)"):
        row = next((v for (lab, _), v in values.items() if lab == label), None)
        if row is None:  # --board-only: a probe not made
            continue
        out.append((row["motion_similarity"] < mgp["motion_similarity"], f"{label} below masquerade-gt-pose on motion_similarity"))
        out.append((row["trajectory_error_cm"] > mgp["trajectory_error_cm"], f"{label} worse than masquerade-gt-pose on trajectory_error_cm"))
    ff = values[("first-frame", "hi2r")]
    key = lambda v: (-(v["exec_sr"] or 0.0), v["trajectory_error_cm"])  # noqa: E731  the board's rule on sim splits
    out.append((key(mgp) < key(ff), "under the board's rule (exec SR, then trajectory error) masquerade-gt-pose ranks "
                                     "above first-frame"))
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--split", default="sim-h2r/test")
    parser.add_argument("--runs", type=Path, default=Path("runs/validity"), help="where missing runs are made")
    parser.add_argument("--board", type=Path, default=Path("runs/board"), help="the board's runs, reused when present")
    parser.add_argument("--board-only", action="store_true",
                        help="only the rows the board's runs hold (no probes made): e.g. sim-epic/seen's embodiment check")
    args = parser.parse_args()
    text, values = table(args.split, args.runs, args.board, args.board_only)
    print(text)
    results = checks(values)
    for ok, what in results:
        print(f"- {'PASS' if ok else 'FAIL'}: {what}")
    return 0 if all(ok for ok, _ in results) else 1


if __name__ == "__main__":
    sys.exit(main())
