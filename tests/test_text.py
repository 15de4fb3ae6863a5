"""``h2r_bench.text.near_names``: the "did you mean" of clip ids (issue 30)."""

import difflib

from h2r_bench.text import near_names

TINY = [f"sim-h2r-tiny-{i:06d}" for i in range(4)]


def test_a_zero_padding_slip_finds_the_clip_difflib_misses():
    assert "sim-h2r-tiny-000000" not in difflib.get_close_matches("sim-h2r-tiny-00000", TINY, n=3)  # the old hint
    assert near_names("sim-h2r-tiny-00000", TINY)[0] == "sim-h2r-tiny-000000"
    assert near_names("sim-h2r-tiny-0000002", TINY)[0] == "sim-h2r-tiny-000002"


def test_ties_go_to_the_nearest_number_and_far_names_to_nobody():
    # every tiny id is as close to 000007 as difflib can tell: the nearest number goes first, not the last in order
    assert near_names("sim-h2r-tiny-000007", TINY) == ["sim-h2r-tiny-000003", "sim-h2r-tiny-000002",
                                                      "sim-h2r-tiny-000001"]
    assert near_names("sim-h2r-tiny-000000", TINY[1:], n=1) == ["sim-h2r-tiny-000001"]
    assert near_names("banana", TINY) == []
    assert near_names("sim-h2r-tiny-000001", TINY, n=1) != ["sim-h2r-tiny-000001"]  # never the typed name itself
