"""The static board in headless Chromium: rows render, tabs switch, sorting orders rows as expected."""

from __future__ import annotations

import shutil
import subprocess
from html.parser import HTMLParser
from pathlib import Path

import pytest

from h2r_bench.leaderboard import build_board, write_submission

pytestmark = pytest.mark.chromium


def _chromium() -> str:
    exe = shutil.which("chromium") or ("/usr/bin/chromium" if Path("/usr/bin/chromium").exists() else None)
    if exe is None:
        pytest.fail("Chromium is not installed; the leaderboard page test needs it. Run scripts/system-deps.sh "
                    "(installs Debian's chromium package).")
    return exe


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
    cmd = [
        _chromium(), "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync", "--disable-extensions",
        f"--user-data-dir={tmp_path / 'chromium-profile'}", "--virtual-time-budget=2000", "--dump-dom",
        page.resolve().as_uri() + fragment,
    ]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=90)
    assert out.returncode == 0, f"chromium failed ({out.returncode}): {out.stderr[-2000:]}"
    dom = _Dom()
    dom.feed(out.stdout)
    assert dom.ready, f"the page script did not finish; DOM starts {out.stdout[:500]!r}"
    return dom


@pytest.fixture
def page(board, synth) -> Path:
    subs = {
        "gt.json": synth.submission("ground-truth", perfect=True, fvd=0.0),
        "copy.json": synth.submission("copy-human", seed=1, fvd=812.4, psnr=19.0),
        "first.json": synth.submission("first-frame", seed=2, fvd=900.0, psnr=18.0),
        "mystery.json": synth.submission("mystery", seed=3, fvd=950.0, psnr=21.0, baseline=False),
        "epic.json": synth.submission("copy-human", split="sim-epic/tiny", seed=4),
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
    assert not dom.panels["sim-epic/tiny"]["hidden"] and dom.panels["sim-h2r/tiny"]["hidden"]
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
