"""``make board``: regenerate, verify and rebuild the committed board, redoing only what changed.

Each board entry (:data:`BOARD_RUNS`: a built-in model, a split, a mode) is made in stages, each a command of the
CLI, and a stamp per entry (``<runs>/<entry>/stamp.json``) records what each stage's result depends on:

* **generate** (``h2r-bench run --execute``: generate, evaluate, execute): the model, its mode, the split's
  manifest hash and the code and shipped weights that make the videos (``GENERATE_CODE``: the model registry,
  the dataset reader, the clip protocol; and the entry's own adapter, ``model_code``);
* **evaluate** (``h2r-bench run --resume --execute``: the same videos evaluated and executed again): the
  prediction files (their sha256), the split, and the code and weights that score them (``EVALUATE_CODE``: the
  metrics, the evaluator, the pose estimator and controller, the simulator);
* **verify** (``h2r-bench leaderboard verify --rerun --execute``: every number recomputed from the videos, the
  model rerun in its mode, exec SR executed again, the board's record written): all of the above and the code
  that makes and signs the record (``VERIFY_CODE``; the ranking and the renderers only rebuild the board's files).

A stage is redone when one of its inputs differs from the stamp (the reason is printed: "metric code changed",
"no stamp", ...), and every later stage with it, except that verify stops early where the board's record still
says what it would say today (``record_stands``: the run just made has the record's prediction files and the board
entry's numbers bit for bit, the leaderboard code is the record's): a refactor of the scored code then costs one
evaluation of each entry, not a rerun of every model. ``--force`` redoes all. An entry whose inputs are unchanged is
reported up to date and left alone; the board is built at the end. The stamps live with the runs (``runs/board``,
a scratch folder) and, once an entry is verified, in the board beside its record (``leaderboard/stamps/``,
committed): on a fresh clone, with no run folders, an entry whose board stamp names today's model, split manifest
and code, and whose record checks, is up to date too. So ``make board`` can be spread over several machines or
sessions: each redoes only what the committed stamps do not cover.

    python -m h2r_bench.leaderboard.regenerate                   # what changed, then build
    python -m h2r_bench.leaderboard.regenerate --force           # everything (make board FORCE=1)
    python -m h2r_bench.leaderboard.regenerate --only 'sim-h2r__tiny' --dry-run   # what would be redone, and why
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from h2r_bench.codehash import code_digest
from h2r_bench.errors import H2RError

GENERATE_CODE = ("h2r_bench.models", "h2r_bench.dataset", "h2r_bench.protocol", "h2r_bench.calibration",
                 "h2r_bench.runner")  # and the entry's own model (model_code): another adapter's change redoes nothing
EVALUATE_CODE = ("h2r_bench.metrics", "h2r_bench.evaluate", "h2r_bench.scoring", "h2r_bench.policy", "h2r_bench.envs",
                 "h2r_bench.predictions", "h2r_bench.video")
# what verify's record depends on (not the renderers, the ranking rule or this module: a new rule rebuilds the
# board's files without verifying every entry again)
VERIFY_CODE = tuple(f"h2r_bench.leaderboard.{m}" for m in ("verify", "verified", "validate", "signing", "rerun",
                                                             "mode_check", "manifests", "features", "submission",
                                                             "schema"))
STAMP = "stamp.json"
BOARD_STAMPS = "stamps"  # <board>/stamps/<entry>.json: the stamp of the run its record was verified from
STAGES = ("generate", "evaluate", "verify")
STANDS = "record stands: the same videos and numbers"  # verify's line when the record still says what it would
TEST_SPLITS = ("sim-h2r/test", "sim-epic/seen", "sim-epic/unseen")
TINY_SPLITS = ("sim-h2r/tiny", "sim-epic/tiny")


@dataclass(frozen=True)
class BoardRun:
    """One committed board entry: a built-in model in one mode on one split."""

    model: str
    split: str
    mode: str

    @property
    def name(self) -> str:
        return f"{self.model}__{self.split.replace('/', '__')}__{self.mode}"


def _runs(splits: tuple[str, ...]) -> list[BoardRun]:
    per_split = [("ground-truth", "h2r"), ("copy-human", "h2r"), ("first-frame", "hi2r"),
                 ("masquerade-gt-pose", "h2r"), ("masquerade-gt-pose", "hi2r"), ("masquerade", "h2r"),
                 ("masquerade", "hi2r"), ("mitty", "h2r"), ("mitty", "hi2r")]
    return [BoardRun(model, split, mode) for split in splits for model, mode in per_split]


BOARD_RUNS: tuple[BoardRun, ...] = tuple(_runs(TINY_SPLITS) + _runs(TEST_SPLITS))


MODEL_NEEDS = {"h2r_bench.baselines.masquerade": ("h2r_bench.envs",)}  # Masquerade renders the sim world's Panda


def model_code(model: str) -> tuple[str, ...]:
    """The module or package that holds ``model``'s adapter (``h2r_bench.baselines.masquerade`` for both Masquerade
    models, ``h2r_bench.baselines.trivial`` for the floors; from the model registry), and what it renders with."""
    from h2r_bench.models.registry import model_targets

    parts = model_targets()[model].split(":")[0].split(".")
    adapter = ".".join(parts[:3])  # h2r_bench.baselines.<package or module>
    return (adapter, *MODEL_NEEDS.get(adapter, ()))


def files_digest(hashes: dict[str, str]) -> str:
    """One digest of a run's prediction files (``{clip_id: sha256}``, as a verified record lists them)."""
    import hashlib

    return "sha256:" + hashlib.sha256(json.dumps(hashes, sort_keys=True).encode()).hexdigest()


def stage_inputs(entry: BoardRun, folder: Path) -> dict[str, dict[str, str]]:
    """What each stage's result depends on (compared with the stamp); a stage's inputs include the earlier ones'."""
    from h2r_bench.predictions import finished_clips, prediction_hashes
    from h2r_bench.splits import resolve_split

    generate = {"model": entry.model, "split": entry.split, "mode": entry.mode,
                "manifest_hash": resolve_split(entry.split).manifest_hash,
                "generate_code": code_digest(*GENERATE_CODE, *model_code(entry.model))}
    pred = folder / "predictions"
    hashes = prediction_hashes(pred, sorted(finished_clips(pred))) if pred.is_dir() else {}
    evaluate = {**generate, "predictions": files_digest(hashes), "evaluate_code": code_digest(*EVALUATE_CODE)}
    return {"generate": generate, "evaluate": evaluate,
            "verify": {**evaluate, "verify_code": code_digest(*VERIFY_CODE)}}


# Names for the stamp's fields in the reasons printed
WHAT = {"model": "model", "split": "split", "mode": "mode", "manifest_hash": "split manifest",
        "generate_code": "model code", "predictions": "prediction files", "evaluate_code": "metric or simulator code",
        "verify_code": "leaderboard code"}


def stale(stamp: dict | None, stage: str, inputs: dict[str, str]) -> str | None:
    """Why ``stage`` must be redone given the entry's ``stamp`` (None: up to date)."""
    if not stamp:
        return "no stamp"
    if stage not in stamp:
        return f"no {stage} since the last run"
    changed = [WHAT.get(k, k) for k in inputs if stamp[stage].get(k) != inputs[k]]
    return f"{', '.join(changed)} changed" if changed else None


def load_stamp(folder: Path, name: str = STAMP) -> dict | None:
    from h2r_bench import safejson

    try:
        stamp = safejson.load_path(folder / name)
    except (OSError, safejson.JSONProblems):
        return None
    return stamp if isinstance(stamp, dict) else None


def write_stamp(folder: Path, stamp: dict, name: str = STAMP) -> None:
    from h2r_bench.atomic import write_json_atomic

    folder.mkdir(parents=True, exist_ok=True)
    write_json_atomic(folder / name, stamp)


def _call(cmd: list[str], log: Path) -> None:
    """Run one stage's command, its output appended to ``log``. The board's entries are made offline (CLIP and
    DreamSim n/a, arm judge only) unless the maintainer sets HF_HUB_OFFLINE otherwise: the same numbers on every
    machine, whatever its caches hold."""
    import os

    env = {**os.environ, "HF_HUB_OFFLINE": os.environ.get("HF_HUB_OFFLINE", "1")}
    log.parent.mkdir(parents=True, exist_ok=True)
    with open(log, "a") as out:
        out.write(f"$ {' '.join(cmd)}\n")
        out.flush()
        done = subprocess.run(cmd, stdout=out, stderr=subprocess.STDOUT, env=env)
    if done.returncode:
        raise SystemExit(f"failed ({done.returncode}): {' '.join(cmd)}; see {log}")


def board_stamps(record: Path) -> Path:
    """The folder where the board keeps its entries' stamps, each named as the entry's record ``record``."""
    return record.parent.parent / BOARD_STAMPS


def covered_by_board(entry: BoardRun, folder: Path, record: Path) -> bool:
    """No run of ``entry`` on this machine, but the board's stamp of its record names today's inputs for every
    stage (the prediction files: those the record lists) and the record checks: made elsewhere, still current."""
    from h2r_bench import safejson

    stamp = load_stamp(board_stamps(record), record.name)
    if not stamp or not record.is_file():
        return False
    try:
        listed = safejson.load_path(record).get("predictions")
    except (OSError, safejson.JSONProblems, AttributeError):
        return False
    if not isinstance(listed, dict):
        return False
    inputs = stage_inputs(entry, folder)
    for stage in STAGES[1:]:
        inputs[stage]["predictions"] = files_digest(listed)
    return all(stale(stamp, stage, inputs[stage]) is None for stage in STAGES) and record_fails(record) is None


def record_fails(record: Path) -> str | None:
    """Why the board's record of an entry does not make it verified (a rotated key, an edited entry), or None."""
    from h2r_bench import safejson
    from h2r_bench.leaderboard.signing import load_public_key
    from h2r_bench.leaderboard.verified import load_record, record_problem

    board = record.parent.parent
    entry = board / "submissions" / record.name
    try:
        sub = safejson.load_path(entry)
        public = load_public_key(board)
    except (OSError, safejson.JSONProblems, H2RError):
        return "the entry or the board's key cannot be read"
    why = record_problem(load_record(board, entry), sub, public, entry)
    return f"the record does not check ({why})" if why else None


PROVENANCE = ("created_utc", "environment")  # when and on what a metrics.json was made: not what it says


def numbers(metrics: object) -> object:
    """A metrics.json without its :data:`PROVENANCE` (what an early cutoff compares)."""
    return {k: v for k, v in metrics.items() if k not in PROVENANCE} if isinstance(metrics, dict) else metrics


def record_stands(entry: BoardRun, folder: Path, record: Path) -> bool:
    """After changed code made or scored ``entry`` again: the board's record still says what verify would say today,
    so verify (the model's rerun, a second execution) is not redone (a build system's *early cutoff*). It stands
    when it checks, the leaderboard code is the one that wrote it, and the run just made has the record's prediction
    files (bit for bit: the generate stage was itself a rerun of today's model), the board entry's metrics (all but
    when and on what machine they were made) and features, the record's exec numbers and estimator, and the model
    facts the registry gives today."""
    from h2r_bench import safejson
    from h2r_bench.leaderboard.mode_check import load_run_record
    from h2r_bench.leaderboard.rerun import model_facts
    from h2r_bench.leaderboard.verify import EXECUTION
    from h2r_bench.predictions import finished_clips, prediction_hashes

    verified = (load_stamp(board_stamps(record), record.name) or {}).get("verify") or {}
    if verified.get("verify_code") != code_digest(*VERIFY_CODE) or record_fails(record):
        return False
    try:
        rec = safejson.load_path(record)
        sub = safejson.load_path(folder / "submission.json")
        shown = safejson.load_path(record.parent.parent / "submissions" / record.name)
        executed = safejson.load_path(folder / "execute.json")
    except (OSError, safejson.JSONProblems):
        return False
    pred = folder / "predictions"
    run_record, problem = load_run_record(pred)
    exec_sr = rec.get("exec_sr") or {}
    return (problem is None and rec.get("predictions") == prediction_hashes(pred, sorted(finished_clips(pred)))
            and numbers(sub.get("metrics")) == numbers(shown.get("metrics"))
            and sub.get("features") == shown.get("features")
            and exec_sr.get("executed") is True and exec_sr.get("estimator") == executed.get("estimator")
            and all(exec_sr.get(n) == (executed.get(n) or {}).get("value") for n in EXECUTION)
            and rec.get("model") == model_facts(run_record, sub, (rec.get("model") or {}).get("rerun") is True))


def adoptable(entry: BoardRun, folder: Path) -> bool:
    """A run folder without a stamp whose run record is this entry's on today's split version (``--adopt``)."""
    from h2r_bench import safejson
    from h2r_bench.splits import resolve_split

    try:
        record = safejson.load_path(folder / "run.json")
    except (OSError, safejson.JSONProblems):
        return False
    want = {"model": entry.model, "split": entry.split, "mode": entry.mode,
            "manifest_hash": resolve_split(entry.split).manifest_hash}
    return (folder / "execute.json").is_file() and all(record.get(k) == v for k, v in want.items()) \
        and not record.get("model_args") and not record.get("limit")


def plan(entry: BoardRun, folder: Path, record: Path, force: bool = False,
         adopt: bool = False) -> dict[str, str | None]:
    """Per stage, why it must be redone (None: up to date); a redone stage redoes every later one. ``adopt``: a run
    without a stamp (made before stamps, or by hand) keeps its videos; it is evaluated and verified again, and
    verify's rerun of the model is what proves the videos are today's model's."""
    stamp = load_stamp(folder) or {}
    if not force and not stamp and not (folder / "execute.json").is_file() and covered_by_board(entry, folder, record):
        return dict.fromkeys(STAGES)
    inputs = stage_inputs(entry, folder)
    adopted = adopt and adoptable(entry, folder)
    whys: dict[str, str | None] = {}
    earlier = None
    for stage in STAGES:
        if force:
            why = "forced"
        elif earlier:
            why = f"{earlier} redone"
        elif stage == "generate" and not (folder / "execute.json").is_file():
            why = "no run"
        elif stage == "generate" and not stamp and adopted:
            why = None
        elif stage == "evaluate" and "evaluate" not in stamp and adopted:
            why = "adopted: evaluated again"
        elif stage == "verify" and not record.is_file():
            why = "no record"
        elif stage == "verify" and (failed := record_fails(record)):  # checks the signature: once
            why = failed
        else:
            why = stale(stamp, stage, inputs[stage])
        whys[stage] = why
        earlier = earlier or (stage if why else None)
    return whys


def regenerate(runs: Path, board: Path, *, only: str | None = None, force: bool = False, dry_run: bool = False,
               adopt: bool = False, verify_args: tuple[str, ...] = ()) -> list[tuple[str, str, str]]:
    """Bring every entry up to date; ``(entry, stage, reason or "up to date")`` per stage, in order."""
    import shutil

    h2r = [sys.executable, "-m", "h2r_bench.cli"]
    report = []
    runs.mkdir(parents=True, exist_ok=True)
    for entry in (e for e in BOARD_RUNS if not only or re.search(only, e.name)):
        folder, log = runs / entry.name, runs / f"{entry.name}.log"
        record = board / "verified" / f"{entry.name}.json"
        whys = plan(entry, folder, record, force, adopt)
        report += [(entry.name, stage, whys[stage] or "up to date") for stage in STAGES]
        if dry_run:
            continue
        if not any(whys.values()):
            local = load_stamp(folder)
            if local and load_stamp(board_stamps(record), record.name) != local:
                write_stamp(board_stamps(record), local, record.name)  # verified before the board kept stamps
            continue
        stamp = load_stamp(folder) or {}
        if not stamp and not whys["generate"]:  # adopted: its videos stand, as made by today's model (verify reruns it)
            stamp = {"generate": {**stage_inputs(entry, folder)["generate"], "adopted": True}}
        run = [*h2r, "run", "--model", entry.model, "--split", entry.split, "--mode", entry.mode, "--out", str(folder),
               "--execute", "--no-progress"]
        t0 = time.monotonic()
        if whys["generate"]:  # generates, evaluates and executes: the evaluate stage comes with it
            shutil.rmtree(folder, ignore_errors=True)
            _call(run, log)
            inputs = stage_inputs(entry, folder)
            stamp = {"generate": {**inputs["generate"], "seconds": round(time.monotonic() - t0, 1)},
                     "evaluate": dict(inputs["evaluate"])}
            write_stamp(folder, stamp)
        elif whys["evaluate"]:  # the same videos, scored and executed again
            _call([*run, "--resume"], log)
            stamp["evaluate"] = {**stage_inputs(entry, folder)["evaluate"], "seconds": round(time.monotonic() - t0, 1)}
            write_stamp(folder, stamp)
        if not stamp.get("generate", {}).get("adopted") and record_stands(entry, folder, record):
            stamp["verify"] = {**stage_inputs(entry, folder)["verify"], "record_stands": True}
            write_stamp(folder, stamp)
            write_stamp(board_stamps(record), stamp, record.name)
            report[-1] = (entry.name, "verify", STANDS)
            continue
        t0 = time.monotonic()
        _call([*h2r, "leaderboard", "verify", "--rerun", "--execute", "--board", str(board), "--pred",
               str(folder / "predictions"), str(folder / "submission.json"), "--out",
               str(board / "submissions" / f"{entry.name}.json"), *verify_args], log)
        stamp["verify"] = {**stage_inputs(entry, folder)["verify"], "seconds": round(time.monotonic() - t0, 1)}
        write_stamp(folder, stamp)
        write_stamp(board_stamps(record), stamp, record.name)
    return report


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--runs", type=Path, default=Path("runs/board"), help="the board's run folders and stamps")
    parser.add_argument("--board", type=Path, default=Path("leaderboard"), help="the board folder")
    parser.add_argument("--only", metavar="REGEX", help="only the entries whose name matches, e.g. 'sim-h2r__tiny'")
    parser.add_argument("--force", action="store_true", help="redo every stage of every entry")
    parser.add_argument("--dry-run", action="store_true", help="say what would be redone and why; do nothing")
    parser.add_argument("--adopt", action="store_true",
                        help="keep the videos of run folders that have no stamp (made before stamps): evaluate and "
                        "verify them again; verify's rerun of the model proves they are today's model's")
    parser.add_argument("--manifests", action=argparse.BooleanOptionalAction, default=True,
                        help="register each split's manifest (with its reference features) before verifying")
    args = parser.parse_args(argv)
    import os

    from h2r_bench.leaderboard.signing import KEY_ENV

    if not args.dry_run and not os.environ.get(KEY_ENV):
        print(f"make board signs the board's records: set {KEY_ENV} to the maintainers' private key (never commit it; "
              "see the README's Submitting section), or pass --dry-run to see what would be redone", file=sys.stderr)
        return 2
    h2r = [sys.executable, "-m", "h2r_bench.cli"]
    t0 = time.monotonic()
    if args.manifests and not args.dry_run:
        for split in dict.fromkeys(e.split for e in BOARD_RUNS if not args.only or re.search(args.only, e.name)):
            _call([*h2r, "leaderboard", "add-manifest", "--split", split, "--board", str(args.board)],
                  args.runs / "manifests.log")
    report = regenerate(args.runs, args.board, only=args.only, force=args.force, dry_run=args.dry_run,
                        adopt=args.adopt)
    for name, stage, why in report:
        print(f"{name:<48} {stage:<7} {why}")
    redone = sum(why != "up to date" for _, _, why in report)
    if not args.dry_run:
        _call([*h2r, "leaderboard", "build", "--board", str(args.board)], args.runs / "build.log")
    print(f"{redone} of {len(report)} stages {'would be ' if args.dry_run else ''}redone"
          + ("" if args.dry_run else f" in {time.monotonic() - t0:.0f} s; board built"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
