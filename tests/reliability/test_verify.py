"""`leaderboard verify` end to end, and validation from an installed package (outside a clone)."""

from __future__ import annotations

import glob
import json
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from h2r_bench.errors import SubmissionError

REPO = Path(__file__).resolve().parents[2]


def _board(tmp_path: Path) -> Path:
    """A board folder with the schema, sim-h2r/tiny registered and a throw-away signing key (tmp_path/board.pem)."""
    from h2r_bench.leaderboard.manifests import SCHEMA_FILE, default_board_dir, register_split
    from h2r_bench.leaderboard.signing import PUBLIC_KEY_FILE, new_key_pair

    board = tmp_path / "board"
    (board / "submissions").mkdir(parents=True)
    shutil.copy(default_board_dir() / SCHEMA_FILE, board / SCHEMA_FILE)
    register_split("sim-h2r/tiny", board)
    private, public = new_key_pair()
    (board / PUBLIC_KEY_FILE).write_bytes(public)
    (tmp_path / "board.pem").write_bytes(private)
    return board


@pytest.mark.slow
def test_verify_records_hashes_and_refuses_a_changed_video(tmp_path):
    from h2r_bench.leaderboard.manifests import SCHEMA_FILE, default_board_dir, register_split
    from h2r_bench.leaderboard.validate import validate_entry
    from h2r_bench.leaderboard.verify import verify_submission
    from h2r_bench.runner import RunConfig, run

    board = _board(tmp_path)
    out = tmp_path / "run"
    run(RunConfig(model="first-frame", split="sim-h2r/tiny", mode="hi2r", out=out, progress=False))
    sub, record = verify_submission(out / "submission.json", out / "predictions", board_dir=board, rerun=True,
                                    execute=False)
    assert set(record["predictions"]) == {r["clip_id"] for r in sub["metrics"]["per_clip"]}
    assert any(line.startswith("rerun: first-frame in mode hi2r") for line in record["mode"]["evidence"])
    path = board / "submissions" / "ff.json"
    path.write_text(json.dumps(sub))
    assert validate_entry(path, board_dir=board)[1].tier == "self-reported"  # no record on the board's side yet
    from h2r_bench.leaderboard.signing import load_private_key
    from h2r_bench.leaderboard.verified import make_record, write_record

    write_record(board, path, make_record(path, record))  # unsigned: no tier
    assert validate_entry(path, board_dir=board)[1].tier == "self-reported"
    write_record(board, path, make_record(path, record, load_private_key(tmp_path / "board.pem")))
    assert validate_entry(path, board_dir=board)[1].tier == "verified"
    # the same videos claimed as h2r: the first frames give it away
    claim = json.loads((out / "submission.json").read_text())
    claim["metrics"]["mode"] = claim["metrics"]["run"]["mode"] = "h2r"
    (tmp_path / "claim.json").write_text(json.dumps(claim))
    with pytest.raises(SubmissionError, match="claims h2r, but every generated first frame"):
        verify_submission(tmp_path / "claim.json", out / "predictions", board_dir=board)


@pytest.mark.slow
def test_validate_works_from_an_installed_wheel(tmp_path):
    """The schema and manifests ship in the wheel: validate a committed submission with no clone in sight."""
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", str(REPO),
                    "-w", str(tmp_path / "wheel")], check=True, capture_output=True)
    site = tmp_path / "site"
    zipfile.ZipFile(glob.glob(str(tmp_path / "wheel" / "*.whl"))[0]).extractall(site)
    submission = sorted((REPO / "leaderboard" / "submissions").glob("*.json"))[0]
    code = (
        "import sys; sys.meta_path[:] = [f for f in sys.meta_path if 'editable' not in repr(f).lower()]\n"
        f"sys.path.insert(0, {str(site)!r})\n"
        "from h2r_bench.leaderboard.manifests import default_board_dir; from h2r_bench.leaderboard import validate_file\n"
        f"print(default_board_dir()); validate_file({str(submission)!r}); print('ok')"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path)
    assert done.returncode == 0, done.stderr[-2000:]
    where, ok = done.stdout.split()
    assert where == str(site / "h2r_bench" / "leaderboard_files") and ok == "ok"


@pytest.mark.slow
def test_verify_executes_exec_sr_again_and_writes_the_boards_record(tmp_path, capsys):
    """issue 23: exec SR is re-executed by verify; a submission whose exec SR the videos do not give gets the board's
    execution instead, and says so."""
    from h2r_bench.cli.main import main
    from h2r_bench.leaderboard.validate import validate_entry
    from h2r_bench.leaderboard.verified import load_record
    from h2r_bench.metrics.bootstrap import bootstrap_ci

    board = _board(tmp_path)
    key = ["--signing-key", str(tmp_path / "board.pem")]
    out = tmp_path / "gt"
    assert main(["run", "--model", "ground-truth", "--split", "sim-h2r/tiny", "--out", str(out), "--execute",
                 "--no-progress"]) == 0
    entry = board / "submissions" / "gt.json"
    assert main(["leaderboard", "verify", "--board", str(board), "--pred", str(out / "predictions"),
                 str(out / "submission.json"), "--out", str(entry), *key]) == 0
    assert "exec SR: executed by verify" in capsys.readouterr().out
    record = load_record(board, entry)
    assert record["exec_sr"]["executed"] is True and len(record["predictions"]) == 4
    assert validate_entry(entry, board_dir=board)[1].exec_sr_verified
    # every clip's outcome flipped, self-consistently (rows, aggregate, interval): the simulator disagrees
    import numpy as np

    sub = json.loads((out / "submission.json").read_text())
    m = sub["metrics"]
    for row in m["per_clip"]:
        row["exec_sr"] = 100.0 - row["exec_sr"]
    values = np.array([row["exec_sr"] for row in m["per_clip"]])
    boot = m["bootstrap"]
    lo, hi = bootstrap_ci(values, num_samples=boot["num_samples"], seed=boot["seed"], level=boot["level"])
    m["aggregates"]["exec_sr"].update(value=float(values.mean()), ci95=[lo, hi])
    forged = tmp_path / "forged.json"
    forged.write_text(json.dumps(sub))
    assert main(["leaderboard", "verify", "--board", str(board), "--pred", str(out / "predictions"), str(forged),
                 "--out", str(board / "submissions" / "forged.json"), *key]) == 0
    assert "the submitted exec SR (auto, sim) differed on 4 clips (largest 100); the entry carries the board's " \
        "execution" in capsys.readouterr().out
    forged_record = load_record(board, "forged.json")
    assert forged_record["exec_sr"]["exec_sr"] == record["exec_sr"]["exec_sr"]  # the board's, not the claim
    (board / "submissions" / "forged.json").unlink()
    (board / "verified" / "forged.json").unlink()
    # without re-execution the record says so, and the board tags the entry
    assert main(["leaderboard", "verify", "--board", str(board), "--no-execute", "--pred", str(out / "predictions"),
                 str(out / "submission.json"), "--out", str(entry), *key]) == 0
    assert not validate_entry(entry, board_dir=board)[1].exec_sr_verified
