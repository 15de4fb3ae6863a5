"""issue 30: the board folder is explicit. `--board DIR`, else ./leaderboard of the current folder, else an error
for whatever writes (verify's record, build's files, add-manifest); validate alone falls back to the installed copy.

Every test runs from a folder outside the checkout (tmp_path) and checks that nothing is written anywhere else,
the board installed with the package (here the checkout's leaderboard/, an editable install) least of all.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from h2r_bench.cli.main import main
from h2r_bench.leaderboard.manifests import SCHEMA_FILE, default_board_dir, installed_board_dir

INSTALLED = installed_board_dir()
COMMITTED = default_board_dir() / "submissions" / "copy-human__sim-h2r__tiny__h2r.json"


def _files(folder: Path) -> dict[str, int]:
    """Every file under ``folder`` with its modification time (ns)."""
    return {str(p.relative_to(folder)): p.stat().st_mtime_ns for p in folder.rglob("*") if p.is_file()}


@pytest.fixture
def elsewhere(tmp_path, monkeypatch) -> Path:
    """An empty working folder outside the checkout; the installed board must look the same afterwards."""
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    before = _files(INSTALLED)
    yield work
    assert _files(INSTALLED) == before, "something was written into the board installed with the package"


@pytest.mark.parametrize("argv", [
    ["leaderboard", "build"],
    ["leaderboard", "verify", "--pred", "mine/predictions", "mine/submission.json"],
    ["leaderboard", "add-manifest", "--split", "sim-h2r/tiny"],
], ids=["build", "verify", "add-manifest"])
def test_without_a_board_what_writes_says_what_to_pass(elsewhere, argv, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "no board folder" in err and "--board DIR" in err and "leaderboard init" in err, err
    assert _files(elsewhere) == {}


def test_a_named_board_must_be_a_board(elsewhere, capsys):
    (elsewhere / "empty").mkdir()
    assert main(["leaderboard", "build", "--board", "empty"]) == 2
    assert f"--board empty: holds no {SCHEMA_FILE}" in capsys.readouterr().err
    assert main(["leaderboard", "build", "--board", "nowhere"]) == 2
    assert "--board nowhere: does not exist" in capsys.readouterr().err


def test_validate_checks_against_the_installed_schema_and_manifests_when_there_is_no_board(elsewhere, capsys):
    shutil.copy(COMMITTED, elsewhere / "submission.json")
    assert main(["leaderboard", "validate", "submission.json"]) == 0
    assert "submission.json: ok (copy-human on sim-h2r/tiny" in capsys.readouterr().out


def test_init_then_build_writes_only_into_the_current_folders_leaderboard(elsewhere, capsys):
    assert main(["leaderboard", "init"]) == 0
    assert "leaderboard: a new board" in capsys.readouterr().out
    board = elsewhere / "leaderboard"
    assert (board / SCHEMA_FILE).read_bytes() == (INSTALLED / SCHEMA_FILE).read_bytes()
    assert sorted(p.name for p in (board / "manifests").iterdir()) == sorted(
        p.name for p in (INSTALLED / "manifests").glob("*.json"))
    assert main(["leaderboard", "init"]) == 2  # never over an existing board
    shutil.copy(COMMITTED, board / "submissions" / COMMITTED.name)
    before = _files(elsewhere)
    assert main(["leaderboard", "build"]) == 0
    assert "leaderboard/README.md: written" in capsys.readouterr().out
    after = _files(elsewhere)
    assert sorted(set(after) - set(before)) == ["leaderboard/README.md", "leaderboard/index.html"]
    assert all(after[k] == v for k, v in before.items())
    assert "copy-human" in (board / "README.md").read_text()


@pytest.mark.slow
def test_verify_from_another_folder_writes_the_entry_and_its_record_into_its_leaderboard(elsewhere, capsys):
    """The README's path from a user's own folder: run, verify into ./leaderboard, build; the record that makes the
    entry verified lands beside the entry, not in the installed board."""
    from h2r_bench.leaderboard.signing import PUBLIC_KEY_FILE, new_key_pair

    assert main(["run", "--model", "copy-human", "--out", "mine", "--no-progress"]) == 0
    assert main(["leaderboard", "init"]) == 0
    private, public = new_key_pair()  # the maintainers' pair, throw-away; the private half outside the board
    (elsewhere / "leaderboard" / PUBLIC_KEY_FILE).write_bytes(public)
    (elsewhere / "maintainer.pem").write_bytes(private)
    capsys.readouterr()
    entry = "leaderboard/submissions/copy-human__sim-h2r__tiny__h2r.json"
    before = _files(elsewhere)
    assert main(["leaderboard", "verify", "--pred", "mine/predictions", "mine/submission.json", "--out", entry,
                 "--signing-key", "maintainer.pem"]) == 0
    assert "record leaderboard/verified/copy-human__sim-h2r__tiny__h2r.json" in capsys.readouterr().out
    assert main(["leaderboard", "build"]) == 0
    new = sorted(set(_files(elsewhere)) - set(before))
    assert new == ["leaderboard/README.md", "leaderboard/index.html", entry,
                   "leaderboard/verified/copy-human__sim-h2r__tiny__h2r.json"]
    row = next(line for line in (elsewhere / "leaderboard" / "README.md").read_text().splitlines()
               if "copy-human" in line and line.startswith("|"))
    assert "verified" in row and "self-reported" not in row.replace("exec SR self-reported", "")
