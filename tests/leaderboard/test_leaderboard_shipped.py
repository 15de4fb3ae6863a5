"""The board committed in leaderboard/: every submission validates and the built files are current."""

from pathlib import Path

import pytest

from h2r_bench.leaderboard.board import build_board
from h2r_bench.leaderboard.manifests import default_board_dir
from h2r_bench.leaderboard.validate import validate_file

SUBMISSIONS = sorted((default_board_dir() / "submissions").glob("*.json"))


def test_board_ships_the_baselines():
    names = {p.name for p in SUBMISSIONS}
    assert {"ground-truth__sim-h2r__tiny__h2r.json", "copy-human__sim-h2r__tiny__h2r.json"} <= names


@pytest.mark.parametrize("path", SUBMISSIONS, ids=lambda p: p.stem)
def test_committed_submission_validates(path: Path):
    validate_file(path)


def test_committed_board_is_up_to_date():
    stale = [str(p) for p, changed in build_board(check=True).items() if changed]
    assert not stale, f"rebuild with `h2r-bench leaderboard build` and commit: {stale}"
