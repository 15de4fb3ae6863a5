"""The README's and docs' figures that come from the board (``<!-- board:ENTRY:METRIC -->``) equal the committed board."""

from __future__ import annotations

import pytest

from h2r_bench.errors import H2RError
from h2r_bench.leaderboard import figures


def test_every_board_figure_in_the_docs_is_the_committed_boards():
    assert figures.main(["--check"]) == 0


def test_a_figure_is_set_from_its_entry(tmp_path):
    import json

    (tmp_path / "submissions").mkdir()
    sub = {"metrics": {"aggregates": {"exec_sr": {"value": 86.0}, "trajectory_error_cm": {"value": 0.6161}}}}
    (tmp_path / "submissions" / "gt__sim-h2r__test__h2r.json").write_text(json.dumps(sub))
    text = ("exec SR <!-- board:gt__sim-h2r__test__h2r:exec_sr -->88<!-- /board -->%, error "
            "<!-- board:gt__sim-h2r__test__h2r:trajectory_error_cm -->0.62<!-- /board --> cm")
    new, changed = figures.update(text, tmp_path, "README.md")
    assert new == ("exec SR <!-- board:gt__sim-h2r__test__h2r:exec_sr -->86.0<!-- /board -->%, error "
                   "<!-- board:gt__sim-h2r__test__h2r:trajectory_error_cm -->0.62<!-- /board --> cm")
    assert changed == ["README.md: gt__sim-h2r__test__h2r exec_sr: '88' -> '86.0'"]
    with pytest.raises(H2RError, match="no readable entry missing__x__y__h2r.json"):
        figures.update("<!-- board:missing__x__y__h2r:exec_sr -->1<!-- /board -->", tmp_path, "README.md")
