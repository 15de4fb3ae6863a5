"""The static board in headless Chromium: rows render, tabs switch, sorting orders rows as expected."""

from __future__ import annotations

import shutil
import subprocess
from html.parser import HTMLParser
from pathlib import Path

import pytest

from chromium_page import chromium as _chromium
from chromium_page import dump as _dump
from h2r_bench.leaderboard import build_board, write_submission

pytestmark = pytest.mark.chromium


class _Dom(HTMLParser):
    """Per tab panel: hidden?, row order (method, mode), the header that carries aria-sort."""

    def __init__(self):
        super().__init__()
        self.panels: dict[str, dict] = {}
        self.current: dict | None = None
        self.ready = False

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "body" and a.get("data-ready") == "1":
            self.ready = True
        if tag == "section" and "data-split" in a:
            self.current = self.panels[a["data-split"]] = {"hidden": "hidden" in a, "rows": [], "sorted": None}
        elif tag == "tr" and self.current is not None and "data-method" in a:
            self.current["rows"].append((a["data-method"], a["data-mode"]))
        elif tag == "th" and self.current is not None and "aria-sort" in a:
            self.current["sorted"] = (a["data-key"], a["aria-sort"])

    def handle_endtag(self, tag):
        if tag == "section":
            self.current = None


def render(page: Path, fragment: str, tmp_path: Path) -> _Dom:
    html = _dump(page, fragment, tmp_path)
    dom = _Dom()
    dom.feed(html)
    assert dom.ready, f"the page script did not finish; DOM starts {html[:500]!r}"
    return dom


@pytest.fixture
def page(board, synth) -> Path:
    subs = {
        "gt.json": synth.submission("ground-truth", perfect=True, fvd=0.0),
        # sim splits rank by exec SR, then exec progress: 30 > 20 > 10 gives the FVD order too
        "copy.json": synth.submission("copy-human", seed=1, fvd=812.4, psnr=19.0, trajectory_cm=5.0,
                                      exec_sr=[0] * 4, exec_progress=[30] * 4),
        "first.json": synth.submission("first-frame", seed=2, fvd=900.0, psnr=18.0, trajectory_cm=6.0,
                                       exec_sr=[0] * 4, exec_progress=[20] * 4),
        "mystery.json": synth.submission("mystery", seed=3, fvd=950.0, psnr=21.0, baseline=False, trajectory_cm=7.0,
                                         exec_sr=[0] * 4, exec_progress=[10] * 4),
        "epic.json": synth.submission("copy-human", split="sim-epic/tiny", seed=4, exec_sr=[0] * 4),
        "epic-gt.json": synth.submission("ground-truth", split="sim-epic/tiny", perfect=True, fvd=0.0),
    }
    for name, sub in subs.items():
        write_submission(sub, board / "submissions" / name)
    out = board / "built"
    build_board(board_dir=board, out_dir=out)
    return out / "index.html"


def _methods(panel) -> list[str]:
    return [m for m, _ in panel["rows"]]


def test_page_renders_ranked_rows_and_first_tab(page, tmp_path):
    dom = render(page, "", tmp_path)
    assert set(dom.panels) == {"sim-epic/tiny", "sim-h2r/tiny"}
    # issue 30: the main split's task first (sim-h2r), not the alphabetical first (sim-epic)
    assert not dom.panels["sim-h2r/tiny"]["hidden"] and dom.panels["sim-epic/tiny"]["hidden"]
    assert _methods(dom.panels["sim-h2r/tiny"]) == ["ground-truth", "copy-human", "first-frame", "mystery"]
    assert _methods(dom.panels["sim-epic/tiny"]) == ["ground-truth", "copy-human"]


@pytest.mark.parametrize(
    "fragment, order, sorted_by",
    [
        ("#tab=sim-h2r/tiny&sort=psnr&dir=desc", ["ground-truth", "mystery", "copy-human", "first-frame"],
         ("psnr", "descending")),
        ("#tab=sim-h2r/tiny&sort=psnr&dir=asc", ["first-frame", "copy-human", "mystery", "ground-truth"],
         ("psnr", "ascending")),
        ("#tab=sim-h2r/tiny&sort=fvd&dir=desc", ["mystery", "first-frame", "copy-human", "ground-truth"],
         ("fvd", "descending")),
        # n/a (the oracle has no rank) sorts last in both directions
        ("#tab=sim-h2r/tiny&sort=rank&dir=desc", ["mystery", "first-frame", "copy-human", "ground-truth"],
         ("rank", "descending")),
        ("#tab=sim-h2r/tiny&sort=method", ["copy-human", "first-frame", "ground-truth", "mystery"],
         ("method", "ascending")),
    ],
    ids=["psnr-desc", "psnr-asc", "fvd-desc", "rank-desc-na-last", "method-default-dir"],
)
def test_sort_from_url_fragment(page, tmp_path, fragment, order, sorted_by):
    dom = render(page, fragment, tmp_path)
    panel = dom.panels["sim-h2r/tiny"]
    assert not panel["hidden"] and dom.panels["sim-epic/tiny"]["hidden"]
    assert _methods(panel) == order
    assert panel["sorted"] == sorted_by


def test_header_clicks_sort_and_toggle(page, tmp_path):
    """The real click handler: first click sorts best-first, the second reverses."""
    html = page.read_text(encoding="utf-8")
    clicker = (
        "<script>const b = document.querySelector('section[data-split=\"sim-h2r/tiny\"] th[data-key=mse] button');"
        "document.querySelector('nav button[data-tab=\"sim-h2r/tiny\"]').click(); b.click(); b.click();</script>"
    )
    twice = page.with_name("clicked.html")
    twice.write_text(html.replace("</body>", clicker + "</body>"), encoding="utf-8")
    once = page.with_name("clicked-once.html")
    once.write_text(html.replace("</body>", clicker.replace(" b.click(); b.click();", " b.click();") + "</body>"),
                    encoding="utf-8")
    first = render(once, "", tmp_path).panels["sim-h2r/tiny"]
    assert first["sorted"] == ("mse", "ascending")  # MSE: lower is better, so best first = ascending
    assert _methods(first)[0] == "ground-truth"
    second = render(twice, "", tmp_path).panels["sim-h2r/tiny"]
    assert second["sorted"] == ("mse", "descending")
    assert _methods(second) == list(reversed(_methods(first)))


def test_missing_chromium_fails_with_install_hint(monkeypatch):
    monkeypatch.setattr(shutil, "which", lambda name: None)
    monkeypatch.setattr(Path, "exists", lambda self: False)
    with pytest.raises(pytest.fail.Exception, match="scripts/system-deps.sh"):
        _chromium()


# Measures each tab at the window's size after the page script ran: the page's width against the viewport's,
# every cell's right edge, the picture and its points, and per table the modes and ranks of its rows.
_MEASURE = """<script>(function () {
  const doc = document.documentElement, out = {viewport: doc.clientWidth, panels: {}};
  for (const p of document.querySelectorAll("section[data-split]")) {
    showTab(p.dataset.split);
    const cells = Array.from(p.querySelectorAll("th, td"));
    out.panels[p.dataset.split] = {
      page_width: doc.scrollWidth,
      outside: cells.filter(c => c.getBoundingClientRect().right > doc.clientWidth + 0.5).map(c => c.textContent),
      pictures: p.querySelectorAll("figure.plot svg").length,
      points: Array.from(p.querySelectorAll("svg [data-point]")).map(g => g.dataset.point + " " + g.dataset.mode),
      tables: Array.from(p.querySelectorAll("table")).map(t => Array.from(t.tBodies[0].rows).map(
        r => [r.dataset.mode, r.cells[0].dataset.value])),
    };
  }
  document.body.dataset.layout = JSON.stringify(out);
})();</script>"""


class _Layout(HTMLParser):
    def __init__(self):
        super().__init__()
        self.layout = None

    def handle_starttag(self, tag, attrs):
        if tag == "body" and dict(attrs).get("data-layout"):
            import json

            self.layout = json.loads(dict(attrs)["data-layout"])


def measure(page: Path, fragment: str, tmp_path: Path, window=(1280, 800)) -> dict:
    measured = page.with_name("measured.html")
    measured.write_text(page.read_text(encoding="utf-8").replace("</body>", _MEASURE + "</body>"), encoding="utf-8")
    parser = _Layout()
    parser.feed(_dump(measured, fragment, tmp_path, window))
    assert parser.layout, "the measuring script did not run"
    return parser.layout


@pytest.fixture
def full_page(board, synth) -> Path:
    """A board like the real one: both modes, exec SR, oracles, long names, a paper link."""
    subs = {
        "gt": synth.submission("ground-truth", perfect=True, fvd=0.0, exec_sr=[100, 100, 0, 100]),
        "gt-hi2r": synth.submission("ground-truth", perfect=True, fvd=0.0, mode="hi2r", exec_sr=[100, 100, 0, 100]),
        "copy": synth.submission("copy-human", seed=1, fvd=812.4, psnr=19.0, exec_sr=[0, 0, 0, 0],
                                 exec_progress=[10] * 4),
        "first": synth.submission("first-frame", seed=2, fvd=900.0, mode="hi2r", exec_sr=[0, 0, 0, 0],
                                  exec_progress=[5] * 4),
        "long": synth.submission("a-method-with-a-rather-long-name-v2", seed=3, fvd=950.0, baseline=False,
                                 exec_sr=[0, 100, 0, 0], url="https://example.org/x"),
        "masq": synth.submission("masquerade-gt-pose", seed=5, fvd=1250.0, exec_sr=[0, 0, 0, 0],
                                 exec_progress=[30] * 4),
        "masq-hi2r": synth.submission("masquerade-gt-pose", seed=6, fvd=1350.0, mode="hi2r", exec_sr=[0, 0, 0, 0],
                                      exec_progress=[30] * 4),
        "mitty": synth.submission("mitty", seed=7, fvd=1500.0, exec_sr=[0, 0, 0, 0], exec_progress=[2] * 4),
        "mitty-hi2r": synth.submission("mitty", seed=8, fvd=1400.0, mode="hi2r", exec_sr=[0, 0, 0, 0],
                                       exec_progress=[2] * 4),
        "epic": synth.submission("copy-human", split="sim-epic/tiny", seed=4),
        "epic-gt": synth.submission("ground-truth", split="sim-epic/tiny", perfect=True, fvd=0.0),
    }
    subs["long"]["method"]["paper"] = "https://arxiv.org/abs/0000.00000"
    for name, sub in subs.items():
        write_submission(sub, board / "submissions" / f"{name}.json")
    out = board / "built"
    build_board(board_dir=board, out_dir=out)
    return out / "index.html"


def test_page_fits_1280_by_800_and_each_split_has_its_picture(full_page, tmp_path):
    """issue 22: no page-wide scrollbar and no cell past the window's right edge; one picture per split."""
    layout = measure(full_page, "", tmp_path)
    assert layout["viewport"] <= 1280
    assert set(layout["panels"]) == {"sim-h2r/tiny", "sim-epic/tiny"}
    for split, panel in layout["panels"].items():
        assert panel["page_width"] <= layout["viewport"], (split, panel["page_width"])
        assert panel["outside"] == [], (split, panel["outside"][:5])
        assert panel["pictures"] == 1, split
    assert sorted(layout["panels"]["sim-h2r/tiny"]["points"]) == sorted(
        ["ground-truth h2r", "ground-truth hi2r", "copy-human h2r", "first-frame hi2r",
         "a-method-with-a-rather-long-name-v2 h2r", "masquerade-gt-pose h2r", "masquerade-gt-pose hi2r", "mitty h2r",
         "mitty hi2r"])
    assert 'href="https://arxiv.org/abs/0000.00000"' in full_page.read_text(encoding="utf-8")


@pytest.mark.parametrize("fragment", ["#tab=sim-h2r/tiny&sort=psnr&dir=desc", "#tab=sim-h2r/tiny&sort=method",
                                      "#tab=sim-h2r/tiny&sort=fvd&dir=asc"])
def test_rank_column_stays_the_rank_within_the_mode_after_any_sort(full_page, tmp_path, fragment):
    """issue 22: one table per mode, so '#' never reads 1,1,2,3,2,3 after a sort: each table's ranks are 1..n."""
    tables = measure(full_page, fragment, tmp_path)["panels"]["sim-h2r/tiny"]["tables"]
    assert [sorted({mode for mode, _ in rows}) for rows in tables] == [["h2r"], ["hi2r"]]
    for rows in tables:
        ranks = sorted(int(rank) for _, rank in rows if rank)
        assert ranks == list(range(1, len(ranks) + 1)), rows


# At the window's size, without touching the page's state: the open tab, where its first table's first row ends,
# where the legend starts and whether it is open, each table's folded column keys (display: none) and toggle; then
# the first toggle is clicked and the same is read again.
_FIRST_SCREEN = """<script>(function () {
  function read() {
    const p = Array.from(document.querySelectorAll("section[data-split]")).find(s => !s.hidden);
    const tables = Array.from(p.querySelectorAll("table"));
    const row = tables[0].tBodies[0].rows[0].getBoundingClientRect();
    const legend = document.querySelector("details.legend");
    return {
      split: p.dataset.split, first_row_top: row.top, first_row_bottom: row.bottom,
      legend_top: legend ? legend.getBoundingClientRect().top : null, legend_open: legend ? legend.open : null,
      last_table_bottom: tables[tables.length - 1].getBoundingClientRect().bottom,
      tables: tables.map(t => {
        const b = p.querySelector(`button[aria-controls="${t.id}"]`);
        return {id: t.id, mode: t.dataset.mode,
                folded: Array.from(t.tHead.rows[0].cells).filter(c => getComputedStyle(c).display === "none")
                  .map(c => c.dataset.key),
                in_dom: Array.from(t.tHead.rows[0].cells).map(c => c.dataset.key),
                folded_cells: Array.from(t.tBodies[0].rows[0].cells).filter(c => getComputedStyle(c).display === "none").length,
                toggle: b ? {expanded: b.getAttribute("aria-expanded"), text: b.textContent} : null};
      }),
    };
  }
  const out = {before: read()};
  const b = document.querySelector("section[data-split]:not([hidden]) button[aria-controls]");
  if (b) b.click();
  out.after = read();
  document.body.dataset.layout = JSON.stringify(out);
})();</script>"""


def first_screen(page: Path, fragment: str, tmp_path: Path) -> dict:
    measured = page.with_name("first-screen.html")
    measured.write_text(page.read_text(encoding="utf-8").replace("</body>", _FIRST_SCREEN + "</body>"), encoding="utf-8")
    parser = _Layout()
    parser.feed(_dump(measured, fragment, tmp_path, (1280, 800)))
    assert parser.layout, "the measuring script did not run"
    return parser.layout


def screenshot(page: Path, png: Path, tmp_path: Path, window=(1280, 800)) -> tuple[int, int]:
    """A headless screenshot of the page at ``window``; returns the PNG's (width, height)."""
    import struct

    cmd = [_chromium(), "--headless", "--no-sandbox", "--disable-gpu", "--no-first-run", "--hide-scrollbars",
           "--disable-background-networking", "--disable-component-update", "--disable-sync", "--disable-extensions",
           f"--user-data-dir={tmp_path / 'chromium-shot'}", "--virtual-time-budget=2000",
           f"--window-size={window[0]},{window[1]}", f"--screenshot={png}", page.resolve().as_uri()]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=90)
    assert out.returncode == 0 and png.is_file(), f"chromium failed ({out.returncode}): {out.stderr[-2000:]}"
    data = png.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    return struct.unpack(">II", data[16:24])


@pytest.fixture
def main_page(board, synth) -> Path:
    """A board with the main split (sim-h2r/test) beside the tiny ones, both modes, SR and preference n/a everywhere,
    a Mitty row with its stated size, and notes above the picture (as the real board has)."""
    from h2r_bench.leaderboard import register_manifest

    test = "sim-h2r/test"
    register_manifest(test, synth.fake_hash(test), synth.clip_ids(test, 4), board,
                      features=synth.reference_features(test))
    subs = {
        "gt": synth.submission("ground-truth", split=test, perfect=True, fvd=0.0, exec_sr=[100, 100, 0, 100]),
        "masq": synth.submission("masquerade-gt-pose", split=test, seed=5, fvd=1250.0, exec_sr=[100, 0, 0, 100]),
        "copy": synth.submission("copy-human", split=test, seed=1, fvd=812.4, exec_sr=[0, 0, 0, 0]),
        "mitty": synth.submission("mitty", split=test, seed=7, fvd=1500.0, exec_sr=[0, 0, 0, 0]),
        "first": synth.submission("first-frame", split=test, seed=2, fvd=900.0, mode="hi2r", exec_sr=[0, 0, 0, 0]),
        "mitty-hi2r": synth.submission("mitty", split=test, seed=8, fvd=1400.0, mode="hi2r", exec_sr=[0, 0, 0, 0]),
        "tiny": synth.submission("copy-human", seed=3, fvd=700.0, exec_sr=[0, 0, 0, 0]),
        "epic": synth.submission("copy-human", split="sim-epic/tiny", seed=4),
    }
    for name in ("mitty", "mitty-hi2r"):
        subs[name]["method"]["params"] = "4.04M (tiny, sim-trained)"
    for name, sub in subs.items():
        write_submission(sub, board / "submissions" / f"{name}.json")
    out = board / "built"
    build_board(board_dir=board, out_dir=out)
    return out / "index.html"


def test_the_main_splits_table_is_in_the_first_screen_at_1280_by_800(main_page, tmp_path):
    """issue 30: the first screen was all legend (the tables started near y = 635) and the default tab was
    sim-epic/seen. Now sim-h2r/test is the default tab, its first row ends within 800 px, and the legend is folded
    in a <details> below the tables. The screenshot is the one a reader sees."""
    assert screenshot(main_page, tmp_path / "board.png", tmp_path) == (1280, 800)
    seen = first_screen(main_page, "", tmp_path)["before"]
    assert seen["split"] == "sim-h2r/test"
    assert 0 < seen["first_row_top"] < seen["first_row_bottom"] <= 800, seen
    assert seen["legend_open"] is False and seen["legend_top"] > seen["last_table_bottom"], seen
    assert [t["mode"] for t in seen["tables"]] == ["h2r", "hi2r"]


def test_columns_na_on_every_row_are_folded_behind_a_toggle(main_page, tmp_path):
    """issue 30: SR and preference (n/a on every row) took two columns of every table; they are folded, still in
    the DOM (their cells sort as any other), and a button with aria-expanded / aria-controls shows them."""
    layout = first_screen(main_page, "", tmp_path)
    h2r, hi2r = layout["before"]["tables"]
    for table in (h2r, hi2r):
        assert {"sr", "preference"} <= set(table["folded"]), table
        assert {"sr", "preference"} <= set(table["in_dom"]) and "exec_sr" not in table["folded"]
        assert "exec_progress" not in table["folded"]  # executed entries carry it
        assert table["folded_cells"] == len(table["folded"])
        assert table["toggle"]["expanded"] == "false" and "SR, Preference" in table["toggle"]["text"]
    opened = layout["after"]["tables"][0]
    assert opened["folded"] == [] and opened["folded_cells"] == 0 and opened["toggle"]["expanded"] == "true"
    assert layout["after"]["tables"][1]["folded"] == hi2r["folded"]  # each table has its own toggle
    html = main_page.read_text(encoding="utf-8")
    assert "<noscript><style>" in html  # without the script the columns are shown


def test_the_committed_board_opens_on_sim_h2r_test_with_its_first_row_in_the_first_screen(tmp_path):
    """The real page (leaderboard/index.html, kept current by test_committed_board_is_up_to_date)."""
    committed = Path(__file__).resolve().parents[2] / "leaderboard" / "index.html"
    page = tmp_path / "index.html"
    page.write_text(committed.read_text(encoding="utf-8"), encoding="utf-8")
    seen = first_screen(page, "", tmp_path)["before"]
    assert seen["split"] == "sim-h2r/test"
    assert seen["first_row_bottom"] <= 800, seen


def test_the_readme_shows_the_pages_first_screen():
    """docs/leaderboard.png (scripts/board_screenshot.py) is a 1280 x 800 screenshot, and the README shows it."""
    import struct

    repo = Path(__file__).resolve().parents[2]
    assert "](docs/leaderboard.png)" in (repo / "README.md").read_text(encoding="utf-8")
    data = (repo / "docs" / "leaderboard.png").read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and struct.unpack(">II", data[16:24]) == (1280, 800)
