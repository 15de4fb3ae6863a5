"""Headless Chromium for the tests that look at a built page: one home for the command line (``from chromium_page
import dump``; ``tests/`` is on ``sys.path`` through the root conftest)."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest


def chromium() -> str:
    exe = shutil.which("chromium") or ("/usr/bin/chromium" if Path("/usr/bin/chromium").exists() else None)
    if exe is None:
        pytest.fail("Chromium is not installed; the tests of the built pages need it. Run scripts/system-deps.sh "
                    "(installs Debian's chromium package).")
    return exe


def dump(page: Path, fragment: str, tmp_path: Path, window: tuple[int, int] | None = None) -> str:
    cmd = [
        chromium(), "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync", "--disable-extensions",
        f"--user-data-dir={tmp_path / 'chromium-profile'}", "--virtual-time-budget=2000", "--dump-dom",
        *([f"--window-size={window[0]},{window[1]}"] if window else []), page.resolve().as_uri() + fragment,
    ]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=90)
    assert out.returncode == 0, f"chromium failed ({out.returncode}): {out.stderr[-2000:]}"
    return out.stdout
