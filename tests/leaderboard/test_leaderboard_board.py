"""Ranking and the Markdown/HTML board (rendering only; the page's behaviour is in test_leaderboard_page)."""

from __future__ import annotations

import re

import numpy as np
import pytest

from h2r_bench.errors import SubmissionError
from h2r_bench.leaderboard import build_board, higher_is_better
from h2r_bench.leaderboard.board import collect
from h2r_bench.leaderboard.table import COLUMNS, NOT_EXECUTED, REAL_RULE, Cell, Entry, rank_entries


@pytest.fixture
def filled(board, put, synth):
    """Entries on a split without a simulator (h2r/test: trajectory and execution n/a), and one executed sim entry."""
    real = synth.REAL
    put(synth.submission("copy-human", split=real, seed=1, fvd=812.4, psnr=19.0, sim=False), "copy.json")
    put(synth.submission("ground-truth", split=real, perfect=True, fvd=0.0, sim=False), "gt.json")
    put(synth.submission("tie-low-psnr", split=real, seed=2, fvd=812.4, psnr=17.0, sim=False), "tie.json")
    put(synth.submission("worse-fvd", split=real, seed=3, fvd=900.0, psnr=30.0, sim=False), "worse.json")
    put(synth.submission("copy-human", split=real, seed=4, mode="hi2r", fvd=500.0, sim=False), "copy-hi2r.json")
    put(synth.submission("copy-human", split="sim-epic/tiny", seed=5, exec_sr=[0, 0, 0, 0]), "epic.json")
    return board


def _motion(sub, values):
    """Set every clip's motion similarity (and its aggregate) of a synthetic submission."""
    from h2r_bench.metrics.bootstrap import bootstrap_ci

    m = sub["metrics"]
    for row, v in zip(m["per_clip"], values, strict=True):
        row["motion_similarity"] = float(v)
    arr = np.array(values, dtype=float)
    lo, hi = bootstrap_ci(arr, num_samples=m["bootstrap"]["num_samples"], seed=m["bootstrap"]["seed"])
    m["aggregates"]["motion_similarity"].update(value=float(arr.mean()), ci95=[lo, hi])
    return sub


def test_directions_come_from_the_registry():
    assert not higher_is_better("fvd") and not higher_is_better("mse")
    assert higher_is_better("psnr") and higher_is_better("ssim") and higher_is_better("embodiment")
    assert higher_is_better("exec_sr") and higher_is_better("exec_progress")


def test_a_split_without_a_simulator_ranks_by_its_rule_never_by_fvd_alone(filled):
    boards = {b.split: b for b in collect(filled / "submissions", board_dir=filled)}
    real = boards["h2r/test"]
    assert real.rank_by == REAL_RULE and real.rank_by != ("fvd",) and "fvd" not in real.rank_by
    rows = [(e.rank, e.method, e.mode) for e in real.entries]
    assert rows[0] == (None, "ground-truth", "h2r")  # an oracle (recognised from its data): the ceiling, unranked
    h2r = [e for e in real.entries if e.mode == "h2r" and not e.oracle]
    keys = [e.cells[REAL_RULE[0]].value for e in h2r]
    assert keys == sorted(keys, reverse=higher_is_better(REAL_RULE[0])) and [e.rank for e in h2r] == [1, 2, 3]


def test_sim_tables_rank_by_exec_sr_then_progress_and_never_rank_a_still_video_first(board, put, synth):
    """The simulator's outcome ranks: a still video with the best FVD and trajectory error falls below a method
    whose robot does part of the task; exec SR decides before progress."""
    put(synth.submission("still-best-fvd", seed=1, fvd=100.0, trajectory_cm=1.0, exec_sr=[0, 0, 0, 0]), "a.json")
    put(synth.submission("half-a-push", seed=2, fvd=400.0, trajectory_cm=9.0, exec_sr=[0, 0, 0, 0],
                         exec_progress=[40, 10, 0, 0]), "b.json")
    (b,) = [b for b in collect(board / "submissions", board_dir=board) if b.split == synth.SPLIT]
    assert b.rank_by[:2] == ("exec_sr", "exec_progress")
    assert [(e.rank, e.method) for e in b.entries] == [(1, "half-a-push"), (2, "still-best-fvd")]
    assert any("every ranked entry has exec SR (auto, sim) 0" in note for note in b.notes)
    put(synth.submission("executes", seed=3, fvd=900.0, trajectory_cm=20.0, exec_sr=[0, 100, 0, 0],
                         exec_progress=[0, 100, 0, 0]), "c.json")
    (b,) = [b for b in collect(board / "submissions", board_dir=board) if b.split == synth.SPLIT]
    assert [(e.rank, e.method) for e in b.entries] == [(1, "executes"), (2, "half-a-push"), (3, "still-best-fvd")]
    assert not any("orders nothing" in note for note in b.notes)
    build_board(board_dir=board)
    md = (board / "README.md").read_text()
    assert "Ranked by exec SR (auto, sim) (higher is better), then exec progress (higher is better)" in md
    assert "Ranking follows the primary metric: by expert SR where a study's scores exist" in md


def test_an_entry_that_was_not_executed_is_shown_unranked(board, put, synth):
    """issue 28: without exec SR a sim entry used to rank last whatever it showed; now it is *not executed*."""
    put(synth.submission("executed", seed=1, exec_sr=[0, 0, 0, 0]), "a.json")
    put(synth.submission("never-executed", seed=2, trajectory_cm=0.5), "b.json")
    (b,) = [b for b in collect(board / "submissions", board_dir=board) if b.split == synth.SPLIT]
    assert [(e.rank, e.method, e.unranked) for e in b.entries] == [(1, "executed", None),
                                                                    (None, "never-executed", NOT_EXECUTED)]
    assert any("1 entry was not executed" in note for note in b.notes)
    build_board(board_dir=board)
    assert "| – | never-executed *(self-reported, not executed)*" in (board / "README.md").read_text()


def test_the_rules_never_rank_a_still_or_robotless_video_above_a_moving_one():
    """Hand-made tables: on both kinds of split, an entry whose robot does not move or is not there never ranks
    above one that moves (sim: progress > 0; real: motion similarity > 0)."""
    def entry(name, split, **values):
        cells = {n: Cell(values.get(n)) for n, _, _ in COLUMNS}
        return Entry(name, None, False, "h2r", split, "", 4, cells, "")

    sim = [entry("still", "sim-h2r/test", exec_sr=0.0, exec_progress=0.0, trajectory_error_cm=1.0, fvd=10.0,
                 psnr=30.0, motion_similarity=0.0, embodiment=100.0),
           entry("noise", "sim-h2r/test", exec_sr=0.0, exec_progress=0.0, trajectory_error_cm=30.0, fvd=4000.0,
                 motion_similarity=0.0, embodiment=30.0),
           entry("moves", "sim-h2r/test", exec_sr=0.0, exec_progress=5.0, trajectory_error_cm=12.0, fvd=900.0,
                 psnr=18.0, motion_similarity=0.3, embodiment=90.0)]
    ranked = rank_entries(sim, simulated=True)
    assert ranked[0].method == "moves" and ranked[0].rank == 1 and all(e.rank > 1 for e in ranked[1:])
    real = [entry("still", "h2r/test", fvd=10.0, psnr=30.0, motion_similarity=0.0, dynamic_degree=0.0, embodiment=100.0),
            entry("moves", "h2r/test", fvd=900.0, psnr=18.0, motion_similarity=0.4, dynamic_degree=0.9, embodiment=90.0)]
    ranked = rank_entries(real, simulated=False)
    assert [e.method for e in ranked] == ["moves", "still"]


def test_equal_keys_share_a_rank(board, put, synth):
    for name, seed, value in (("a", 1, 0.5), ("b", 2, 0.5), ("c", 3, 0.2)):
        put(_motion(synth.submission(name, split=synth.REAL, seed=seed, sim=False), [value] * 4), f"{name}.json")
    (b,) = [b for b in collect(board / "submissions", board_dir=board) if b.split == synth.REAL]
    assert [(e.rank, e.method) for e in b.entries] == [(1, "a"), (1, "b"), (3, "c")]


def test_readme_tables_intervals_and_header(filled):
    from h2r_bench.metrics import METRICS

    build_board(board_dir=filled)
    md = (filled / "README.md").read_text()
    assert "`h2r-bench leaderboard build`" in md
    assert f"Ranked by {METRICS[REAL_RULE[0]].label}" in md
    assert "not comparable** to the single-digit FVDs" in md
    # one table per mode: h2r/test h2r and hi2r (no simulator: no execution or trajectory columns), sim-epic/tiny h2r
    assert md.count("| # | Method | Motion sim. ↑ | Dyn. degree ↑ | FVD ↓ | PSNR ↑ | SSIM ↑ | MSE ↓ | Embodiment ↑ |") == 2
    assert md.count("n/a on every row, not shown: SR, Preference, exec SR (auto, sim), exec progress, Traj. error "
                    "(cm), Traj. nDTW, Gripper agr. (%), No-robot frames.") == 2
    gt = next(line for line in md.splitlines() if line.startswith("|") and "ground-truth" in line)
    assert gt.startswith("| – | ground-truth *(oracle, self-reported)* | 1.000 [1.000, 1.000] | "
                         "1.000 [1.000, 1.000] | 0.0 [0.0, 0.0] | 100.00 [100.00, 100.00] |")
    assert re.search(r"\| \d \| copy-human \*\(self-reported\)\* \| 0\.\d{3} \[0\.\d{3}, "
                     r"0\.\d{3}\] \| 0\.\d{3} \[0\.\d{3}, 0\.\d{3}\] \| 812\.4 \[812\.4, 812\.4\] \| 19\.00 "
                     r"\[19\.00, 19\.00\] \| 0\.\d{3} \[0\.\d{3}, 0\.\d{3}\] \| 0\.\d{4} \[", md)
    assert re.search(r"\| \d \| worse-fvd \*\(self-reported\)\* \|", md)
    # the legend after every table
    assert md.index("## sim-epic/tiny") < md.index("## Legend") < md.index("Ranking follows the primary metric")
    assert md.index("## h2r/test") < md.index("## Legend")
    html = (filled / "index.html").read_text()
    assert "ground-truth" in html and 'data-split="h2r/test"' in html
    assert "http://" not in html.replace("http://www.w3.org", "") and "https://" not in html  # nothing to fetch
    assert "<script src" not in html and "<link" not in html


def _md_tables(md: str) -> list[tuple[str, list[list[str]]]]:
    """``[(heading above the table, rows as cell lists)]`` of every Markdown table."""
    tables, heading, rows = [], None, None
    for line in md.splitlines() + [""]:
        if line.startswith("#"):
            heading = line
        if line.startswith("|"):
            rows = (rows or []) + [[c.strip() for c in line.strip("|").split("|")]]
        elif rows is not None:
            tables.append((heading, rows[2:]))
            rows = None
    return tables


def test_readme_has_one_table_per_mode_and_each_ranks_from_1(board, put, synth):
    """issue 30: h2r and hi2r shared one table and the rank restarted at 1 halfway down."""
    put(synth.submission("a", seed=1, fvd=800.0, exec_sr=[100, 0, 0, 0]), "a.json")
    put(synth.submission("b", seed=2, fvd=900.0, exec_sr=[0, 0, 0, 0]), "b.json")
    put(synth.submission("c", seed=3, fvd=700.0, mode="hi2r", exec_sr=[100, 100, 0, 0]), "c.json")
    put(synth.submission("d", seed=4, fvd=600.0, mode="hi2r", exec_sr=[0, 0, 0, 0]), "d.json")
    build_board(board_dir=board)
    tables = _md_tables((board / "README.md").read_text())
    assert [(heading, [row[1].split()[0] for row in rows]) for heading, rows in tables] == [
        ("### h2r: human video + task text", ["a", "b"]), ("### hi2r: also the first robot frame", ["c", "d"])]
    for _, rows in tables:
        assert [row[0] for row in rows] == ["1", "2"]


def test_a_methods_label_is_its_name_then_its_size(board, put, synth):
    """issue 30: Mitty's row read "mitty 4.04M (tiny, sim-trained) params"."""
    mitty = synth.submission("mitty", seed=1, exec_sr=[0] * 4)
    mitty["method"]["params"] = "4.04M (tiny, sim-trained)"
    other = synth.submission("big", seed=2, url="https://example.org/big", exec_sr=[0] * 4)
    other["method"]["params"] = "5B"
    put(mitty, "mitty.json")
    put(other, "big.json")
    build_board(board_dir=board)
    md, html = (board / "README.md").read_text(), (board / "index.html").read_text()
    assert "| mitty (4.04M, tiny, sim-trained) *(self-reported)* |" in md
    assert "[big](<https://example.org/big>) (5B) *(" in md
    assert 'mitty <span class="params">(4.04M, tiny, sim-trained)</span>' in html
    assert 'big</a> <span class="params">(5B)</span>' in html
    assert not [line for line in md.splitlines() if line.startswith("|") and " params" in line]
    assert " params</span>" not in html


def test_an_unranked_entry_that_is_not_an_oracle_shows_a_dash_and_a_tag(board, put, synth):
    """An entry the ranking leaves out (rank None, not an oracle: e.g. not executed on a sim split) renders as "–"
    with the tag *unranked* in both renderers, not as a rank or an error."""
    from h2r_bench.leaderboard.markdown import render_markdown
    from h2r_bench.leaderboard.page import render_html

    put(synth.submission("ranked", seed=1, exec_sr=[100, 0, 0, 0]), "a.json")
    put(synth.submission("left-out", seed=2, exec_sr=[0, 0, 0, 0]), "b.json")
    (b,) = collect(board / "submissions", board_dir=board)
    left = next(e for e in b.entries if e.method == "left-out")
    left.rank = None
    md, html = render_markdown([b]), render_html([b])
    assert "| – | left-out *(self-reported, unranked)* |" in md
    assert re.search(r'<td data-value="">–</td><td data-value="left-out"[^>]*>left-out .*?<span class="tag">unranked'
                     r"</span>", html)
    ranked = next(e for e in b.entries if e.method == "ranked")
    assert "unranked" not in next(line for line in md.splitlines() if "| ranked" in line) and ranked.rank == 1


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

def test_an_unseen_split_shows_each_methods_gap_to_seen(board, put, synth):
    """issue 31: the EPIC splits exist for the seen / unseen kitchens comparison; the board prints it."""
    from h2r_bench.leaderboard import register_manifest

    for split in ("sim-epic/seen", "sim-epic/unseen"):
        register_manifest(split, synth.fake_hash(split), synth.clip_ids(split, 4), board,
                          features=synth.reference_features(split))
    put(synth.submission("m", split="sim-epic/seen", seed=1, exec_sr=[100, 100, 0, 0], exec_progress=[100, 100, 50, 0]),
        "m-seen.json")
    put(synth.submission("m", split="sim-epic/unseen", seed=2, exec_sr=[100, 0, 0, 0], exec_progress=[100, 20, 10, 0]),
        "m-unseen.json")
    put(synth.submission("only-unseen", split="sim-epic/unseen", seed=3, exec_sr=[0] * 4), "other.json")
    boards = {b.split: b for b in collect(board / "submissions", board_dir=board)}
    (gap,) = boards["sim-epic/unseen"].gaps
    assert (gap.method, gap.mode) == ("m", "h2r")
    assert gap.values == {"exec_sr": pytest.approx(-25.0), "exec_progress": pytest.approx(-30.0)}
    assert not boards["sim-epic/seen"].gaps
    build_board(board_dir=board)
    md = (board / "README.md").read_text()
    assert "### Generalization gap: sim-epic/unseen minus sim-epic/seen" in md
    assert "| m | h2r | -25.0 | -30.0 |" in md
    assert "Generalization gap: sim-epic/unseen minus sim-epic/seen" in (board / "index.html").read_text()


def test_a_split_rendered_again_shows_the_shipped_version_by_its_name_and_the_earlier_one_apart(board, put, synth,
                                                                                                 monkeypatch):
    """The sim test splits ship with h2r-bench; rows made on an earlier rendering of one (other bytes, its manifest
    kept) form their own table, named so, until they are made again; the seen / unseen gap uses the shipped one."""
    from h2r_bench.leaderboard import board as board_module
    from h2r_bench.leaderboard import register_manifest

    earlier = synth.fake_hash("an earlier rendering of sim-epic/seen")
    for split, digest in (("sim-epic/seen", synth.fake_hash("sim-epic/seen")), ("sim-epic/seen", earlier),
                          ("sim-epic/unseen", synth.fake_hash("sim-epic/unseen"))):
        path = register_manifest(split, digest, synth.clip_ids(split, 4), board,
                                 features=synth.reference_features(split))
        path.rename(path.with_name(f"{path.stem}-{digest[7:15]}.json"))  # one file per version
    monkeypatch.setattr(board_module, "shipped_manifest", lambda split: synth.fake_hash(split))
    put(synth.submission("m", split="sim-epic/seen", seed=1, exec_sr=[100, 100, 0, 0]), "m-seen.json")
    old = synth.submission("m", split="sim-epic/seen", seed=4, exec_sr=[0] * 4)
    old["metrics"]["manifest_hash"] = old["metrics"]["run"]["manifest_hash"] = earlier
    put(old, "m-seen-earlier.json")
    put(synth.submission("m", split="sim-epic/unseen", seed=2, exec_sr=[100, 0, 0, 0]), "m-unseen.json")
    boards = collect(board / "submissions", board_dir=board)
    assert sorted(b.label for b in boards) == ["sim-epic/seen", f"sim-epic/seen (earlier rendering {earlier[7:19]})",
                                               "sim-epic/unseen"]
    (gap,) = next(b for b in boards if b.split == "sim-epic/unseen").gaps
    assert gap.values["exec_sr"] == pytest.approx(25.0 - 50.0)  # against the shipped version's 50, not the earlier 0
    assert board_module.version_label("a/b", earlier, 2, None) == f"a/b ({earlier[7:19]})"  # nothing shipped
    assert board_module.version_label("sim-epic/seen", earlier, 1, synth.fake_hash("sim-epic/seen")) == \
        "sim-epic/seen"  # one version: its plain name


def test_the_rules_measured_agreement_is_printed_above_the_table(filled):
    """issue 28: a split without a simulator prints how well its rule agrees with exec progress (the validity panel's
    rule-agreement.json); a measurement of another rule than the one ranking is refused."""
    import json

    from h2r_bench.errors import H2RError
    from h2r_bench.leaderboard.table import AGREEMENT_FILE, SIM_RULE

    record = {"real": {"keys": list(REAL_RULE), "entries": 22, "tau": {"sim-h2r/test h2r": 0.74, "sim-epic/seen h2r": 0.81}},
              "sim": {"keys": list(SIM_RULE), "entries": 22, "tau": {"sim-h2r/test h2r": 0.93}}}
    (filled / AGREEMENT_FILE).write_text(json.dumps(record))
    boards = {b.split: b for b in collect(filled / "submissions", board_dir=filled)}
    assert any("agrees with the simulator's exec progress at Kendall tau 0.74 to 0.81 on the real-format views of "
               "sim-h2r/test and sim-epic/seen" in n for n in boards["h2r/test"].notes)
    assert any("Kendall tau 0.93 on sim-h2r/test, per split" in n for n in boards["sim-epic/tiny"].notes)
    record["real"]["keys"] = ["fvd"]
    (filled / AGREEMENT_FILE).write_text(json.dumps(record))
    with pytest.raises(H2RError, match="the real rule measured is \\['fvd'\\]"):
        collect(filled / "submissions", board_dir=filled)
