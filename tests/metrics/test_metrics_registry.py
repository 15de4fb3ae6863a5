"""The metrics registry is the one declaration of every metric: what reads it, and the docs' copy of it."""

from __future__ import annotations

import re
from pathlib import Path

from h2r_bench.metrics import GROUPS, METRICS
from h2r_bench.metrics.registry import markdown_table

DOCS = Path(__file__).resolve().parents[2] / "docs" / "metrics.md"


def test_docs_hold_the_registry_table():
    text = DOCS.read_text()
    block = re.search(r"<!-- registry table.*?-->\n(.*?)<!-- end registry table -->", text, re.S)
    assert block and block.group(1) == markdown_table(), "regenerate with h2r_bench.metrics.registry.markdown_table()"


def test_every_metric_is_well_formed():
    for name, m in METRICS.items():
        assert m.group in GROUPS and m.lower <= m.upper and m.decimals >= 0 and m.label and m.description, name
        assert m.format(None) == "n/a" and m.format(float("nan")) == "n/a"
    assert METRICS["fvd"].format_interval([0.0, 2.554e-12]) == "[0.0, 0.0]"  # at the metric's precision
    assert METRICS["psnr"].format(-0.0001) == "0.00"  # never "-0.00"
    scorers = {g.scorer for g in GROUPS.values() if g.scorer}
    assert scorers == {"h2r_bench.metrics.pixel:PixelScorer", "h2r_bench.metrics.motion:MotionScorer",
                       "h2r_bench.policy.scorer:TrajectoryScorer", "h2r_bench.metrics.embodiment:EmbodimentScorer"}


def test_the_summary_the_plot_and_the_board_list_what_the_registry_lists():
    """A metric added to the registry appears in the printed summary and the board without editing them."""
    from h2r_bench.cli.run import summary
    from h2r_bench.leaderboard.table import COLUMNS

    assert [c[0] for c in COLUMNS] == [n for n, m in METRICS.items() if m.board]
    aggregates = {n: {"value": 1.0, "ci95": [0.5, 1.5], "n": 2} for n in METRICS}
    aggregates["fvd"]["note"] = "standard FVD"
    text = summary({"model": {"name": "m"}, "split": "s/t", "mode": "h2r", "num_clips": 2,
                    "manifest_hash": "sha256:" + "0" * 64, "aggregates": aggregates})
    for name in METRICS:
        assert re.search(rf"^  {name}\b", text, re.M), name
