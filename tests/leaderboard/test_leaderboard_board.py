"""Ranking and the Markdown/HTML board (rendering only; the page's behaviour is in test_leaderboard_page)."""

from __future__ import annotations

import re

import pytest

from h2r_bench.errors import SubmissionError
from h2r_bench.leaderboard import build_board, higher_is_better
from h2r_bench.leaderboard.board import collect


@pytest.fixture
def filled(board, put, synth):
    """Entries without robot state (trajectory n/a): ranked by FVD, then PSNR."""
    put(synth.submission("copy-human", seed=1, fvd=812.4, psnr=19.0, sim=False), "copy.json")
    put(synth.submission("ground-truth", perfect=True, fvd=0.0, sim=False), "gt.json")
    put(synth.submission("tie-low-psnr", seed=2, fvd=812.4, psnr=17.0, sim=False), "tie.json")
    put(synth.submission("worse-fvd", seed=3, fvd=900.0, psnr=30.0, sim=False), "worse.json")
    put(synth.submission("copy-human", seed=4, mode="hi2r", fvd=500.0, sim=False), "copy-hi2r.json")
    put(synth.submission("copy-human", split="sim-epic/tiny", seed=5, sim=False), "epic.json")
    return board


def test_directions_come_from_the_registry():
    assert not higher_is_better("fvd") and not higher_is_better("mse")
    assert higher_is_better("psnr") and higher_is_better("ssim") and higher_is_better("embodiment")


def test_rank_by_fvd_then_psnr_within_split_and_mode(filled):
    boards = {b.split: b for b in collect(filled / "submissions", board_dir=filled)}
    assert list(boards) == ["sim-epic/tiny", "sim-h2r/tiny"]
    rows = [(e.rank, e.method, e.mode) for e in boards["sim-h2r/tiny"].entries]
    assert rows == [
        (None, "ground-truth", "h2r"),  # an oracle (recognised from its data): the ceiling, unranked
        (1, "copy-human", "h2r"),  # same FVD as tie-low-psnr, higher PSNR
        (2, "tie-low-psnr", "h2r"),
        (3, "worse-fvd", "h2r"),  # a worse FVD ranks below despite the best PSNR
        (1, "copy-human", "hi2r"),
    ]


def test_sim_tables_rank_by_exec_sr_then_trajectory_error_not_by_fvd(board, put, synth):
    """The primary metric ranks: a still video with the best FVD ("first-frame") falls below a method whose robot
    moves as the recorded one; where every ranked entry executes at 0 the board says exec SR orders nothing."""
    put(synth.submission("still-best-fvd", seed=1, fvd=100.0, trajectory_cm=11.0, exec_sr=[0, 0, 0, 0]), "a.json")
    put(synth.submission("tracks-the-hand", seed=2, fvd=400.0, trajectory_cm=2.5, exec_sr=[0, 0, 0, 0]), "b.json")
    (b,) = collect(board / "submissions", board_dir=board)
    assert b.rank_by == ("exec_sr", "trajectory_error_cm")
    assert [(e.rank, e.method) for e in b.entries] == [(1, "tracks-the-hand"), (2, "still-best-fvd")]
    assert any("every ranked entry has exec SR (auto, sim) 0" in note and "Traj. error" in note for note in b.notes)
    put(synth.submission("executes", seed=3, fvd=900.0, trajectory_cm=6.0, exec_sr=[0, 100, 0, 0]), "c.json")
    (b,) = collect(board / "submissions", board_dir=board)
    assert [(e.rank, e.method) for e in b.entries] == [(1, "executes"), (2, "tracks-the-hand"), (3, "still-best-fvd")]
    assert not any("orders nothing" in note for note in b.notes)
    build_board(board_dir=board)
    md = (board / "README.md").read_text()
    assert "Ranked by exec SR (auto, sim) (higher is better), then Traj. error (cm) (lower is better)." in md
    assert "Ranking follows the primary metric: by expert SR where a study's scores exist" in md


def test_equal_keys_share_a_rank(board, put, synth):
    put(synth.submission("a", seed=1, fvd=100.0, psnr=20.0, sim=False), "a.json")
    put(synth.submission("b", seed=2, fvd=100.0, psnr=20.0, sim=False), "b.json")
    put(synth.submission("c", seed=3, fvd=200.0, psnr=20.0, sim=False), "c.json")
    (b,) = collect(board / "submissions", board_dir=board)
    assert [(e.rank, e.method) for e in b.entries] == [(1, "a"), (1, "b"), (3, "c")]


def test_readme_tables_intervals_and_header(filled):
    build_board(board_dir=filled)
    md = (filled / "README.md").read_text()
    assert "`h2r-bench leaderboard build`" in md
    assert "Ranked by FVD (lower is better), then PSNR (higher is better)." in md
    assert "not comparable** to the single-digit FVDs" in md
    assert md.count("| # | Method | Mode | SR ↑ | Preference ↑ | exec SR (auto, sim) ↑ | Traj. error (cm) ↓ | Traj. nDTW ↑ "
                    "| Gripper agr. (%) ↑ | No-robot frames ↓ | Motion sim. ↑ | Dyn. degree ↑ | FVD ↓ | PSNR ↑ | SSIM ↑ "
                    "| MSE ↓ | Embodiment ↑ |") == 2
    na7 = " | ".join(["n/a"] * 7)
    gt = next(line for line in md.splitlines() if line.startswith("|") and "ground-truth" in line)
    assert gt.startswith(f"| – | ground-truth *(baseline, oracle, self-reported)* | h2r | {na7} | 1.000 [1.000, 1.000] | "
                         "1.000 [1.000, 1.000] | 0.0 [0.0, 0.0] | 100.00 [100.00, 100.00] |")
    assert re.search(r"\| 1 \| copy-human \*\(baseline, self-reported\)\* \| h2r \| (n/a \| ){7}0\.\d{3} \[0\.\d{3}, "
                     r"0\.\d{3}\] \| 0\.\d{3} \[0\.\d{3}, 0\.\d{3}\] \| 812\.4 \[812\.4, 812\.4\] \| 19\.00 "
                     r"\[19\.00, 19\.00\] \| 0\.\d{3} \[0\.\d{3}, 0\.\d{3}\] \| 0\.\d{4} \[", md)
    assert f"| 3 | worse-fvd *(baseline, self-reported)* | h2r | {na7} |" in md
    html = (filled / "index.html").read_text()
    assert "ground-truth" in html and 'data-split="sim-h2r/tiny"' in html
    assert "http://" not in html.replace("http://www.w3.org", "") and "https://" not in html  # nothing to fetch
    assert "<script src" not in html and "<link" not in html


def test_hostile_text_is_escaped(board, put, synth):
    put(synth.submission('<img src=x onerror=alert(1)> | `x`', url="https://e.org/?q=1&r=)"), "evil.json")
    build_board(board_dir=board)
    md = (board / "README.md").read_text()
    assert not re.search(r"(?<!\\)<img", md) and r"\<img src=x onerror=alert(1)\> \| \`x\`" in md
    html = (board / "index.html").read_text()
    assert "<img" not in html and "&lt;img src=x onerror=alert(1)&gt;" in html
    assert 'href="https://e.org/?q=1&amp;r=)"' in html
    assert "(<https://e.org/?q=1&r=%29>)" in md


def test_build_refuses_invalid_and_duplicate_submissions(board, put, synth):
    put(synth.submission("a", seed=1), "a.json")
    put(synth.submission("a", seed=2), "a-again.json")
    bad = synth.submission("b", seed=3)
    bad["metrics"]["aggregates"]["psnr"]["value"] += 1
    put(bad, "b.json")
    with pytest.raises(SubmissionError) as info:
        build_board(board_dir=board)
    text = "\n".join(info.value.problems)
    assert "b.json: metrics.aggregates.psnr.value" in text
    assert "a.json: method.name: 'a' on sim-h2r/tiny (h2r) is also in a-again.json" in text
    assert not (board / "README.md").exists()


def test_build_is_deterministic_and_check_mode(filled):
    first = build_board(board_dir=filled)
    assert all(first.values())
    text = (filled / "index.html").read_text()
    assert not any(build_board(board_dir=filled).values())
    assert (filled / "index.html").read_text() == text
    (filled / "README.md").write_text("stale")
    changed = build_board(board_dir=filled, check=True)
    assert changed == {filled / "README.md": True, filled / "index.html": False}
    assert (filled / "README.md").read_text() == "stale"


def test_empty_board(board):
    build_board(board_dir=board)
    assert "No submissions yet." in (board / "README.md").read_text()


def test_schema_is_generated_from_the_metrics_registry():
    """The committed schema's metric parts are what `python -m h2r_bench.leaderboard.schema` writes from METRICS."""
    import json
    import math

    from h2r_bench.leaderboard.schema import apply_registry, main, required_aggregates, schema_path
    from h2r_bench.leaderboard.submission import load_schema
    from h2r_bench.metrics import METRICS

    assert main(["--check"]) == 0
    committed = json.loads(schema_path().read_text())
    assert apply_registry(committed) == committed
    defs = load_schema()["$defs"]
    row = defs["clip_row"]["properties"]
    assert set(row) == {"clip_id", "diagnostics"} | {n for n, m in METRICS.items() if m.per_clip}
    aggregates = defs["metrics"]["properties"]["aggregates"]
    assert aggregates["required"] == required_aggregates() and "exec_sr" not in aggregates["required"]
    for name, info in METRICS.items():
        spec = aggregates["properties"][name]
        spec = spec["anyOf"][1] if "anyOf" in spec else spec
        bounds = spec["properties"]["value"]
        assert bounds.get("minimum") == info.lower, name
        assert bounds.get("maximum", math.inf) == info.upper, name
        floor = spec["properties"]["floor"]["properties"]["value"]  # a floor stays inside its metric's range
        assert (floor.get("minimum"), floor.get("maximum", math.inf)) == (info.lower, info.upper), name
        if info.per_clip and info.values:  # exec SR: exactly 0 or 100 per clip
            assert row[name]["enum"] == list(info.values), name
        elif info.per_clip:
            assert (row[name].get("minimum"), row[name].get("maximum", math.inf)) == (info.lower, info.upper), name
            assert row[name].get("multipleOf") == (1 if info.whole else None), name  # counts are whole