"""docs/leaderboard.png: the board page's first screen as a reader sees it (headless Chromium, 1280 x 800).

    .venv/bin/python scripts/board_screenshot.py                     # leaderboard/index.html -> docs/leaderboard.png
    .venv/bin/python scripts/board_screenshot.py --page built/index.html --out /tmp/board.png --size 1440x900

Run it after `h2r-bench leaderboard build` when the page changes; the README shows the picture. Needs Debian's
chromium (scripts/system-deps.sh installs it); the page needs no network.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def screenshot(page: Path, out: Path, width: int = 1280, height: int = 800) -> Path:
    """Write the first ``width`` x ``height`` pixels of ``page`` to ``out`` (PNG)."""
    exe = shutil.which("chromium") or "/usr/bin/chromium"
    if not Path(exe).exists():
        raise SystemExit("chromium is not installed: run scripts/system-deps.sh (Debian's chromium package)")
    if not page.is_file():
        raise SystemExit(f"--page {page}: no such file; build the board first (`h2r-bench leaderboard build`)")
    out.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="board-shot-") as profile:
        done = subprocess.run(
            [exe, "--headless", "--no-sandbox", "--disable-gpu", "--no-first-run", "--hide-scrollbars",
             "--disable-background-networking", "--disable-component-update", "--disable-sync", "--disable-extensions",
             f"--user-data-dir={profile}", "--virtual-time-budget=2000", f"--window-size={width},{height}",
             f"--screenshot={out.resolve()}", page.resolve().as_uri()],
            capture_output=True, text=True, timeout=120)
    if done.returncode != 0 or not out.is_file():
        raise SystemExit(f"chromium failed ({done.returncode}): {done.stderr[-2000:]}")
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--page", type=Path, default=REPO / "leaderboard" / "index.html")
    parser.add_argument("--out", type=Path, default=REPO / "docs" / "leaderboard.png")
    parser.add_argument("--size", default="1280x800", help="WIDTHxHEIGHT of the window (default 1280x800)")
    args = parser.parse_args(argv)
    try:
        width, height = (int(v) for v in args.size.lower().split("x"))
    except ValueError:
        parser.error(f"--size {args.size!r}: expected WIDTHxHEIGHT, e.g. 1280x800")
    print(f"wrote {screenshot(args.page, args.out, width, height)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
