"""Run folders for studies (run.json + predictions, no evaluation) and a headless Chromium driven over CDP."""

from __future__ import annotations

import fcntl
import json
import os
import select
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest

from h2r_bench.dataset import layout
from h2r_bench.dataset.loader import PairedClipDataset
from h2r_bench.predictions import write_prediction
from h2r_bench.splits import resolve_split

SPLIT = "sim-h2r/tiny"


def fake_run(folder: Path, model: str, make, mode: str = "hi2r", limit: int | None = None) -> Path:
    """A run folder as `h2r-bench run` leaves it before evaluation: run.json and predictions/."""
    split = resolve_split(SPLIT)
    data = PairedClipDataset(split.root)
    for clip_id in split.clip_ids[:limit]:
        write_prediction(folder / "predictions", clip_id, make(data, clip_id))
    (folder / "run.json").write_text(json.dumps({"model": model, "model_args": {}, "split": split.name,
                                                 "manifest_hash": split.manifest_hash, "mode": mode, "seed": 0,
                                                 "limit": limit}))
    return folder


@pytest.fixture(scope="session")
def runs(tmp_path_factory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("runs")
    robot = lambda d, c: d.video(c, layout.ROBOT_KEY)  # noqa: E731
    human = lambda d, c: d.video(c, layout.HUMAN_KEY)  # noqa: E731
    first = lambda d, c: np.repeat(d.video(c, layout.ROBOT_KEY)[:1], 41, axis=0)  # noqa: E731
    return {"ground-truth": fake_run(root / "gt", "ground-truth", robot),
            "copy-human": fake_run(root / "copy", "copy-human", human),
            "first-frame": fake_run(root / "first", "first-frame", first)}


def chromium_path() -> str:
    from chromium_page import chromium  # one home for finding Chromium (tests/chromium_page.py)

    return chromium()


def _high(fd: int) -> int:
    high = fcntl.fcntl(fd, fcntl.F_DUPFD_CLOEXEC, 10)
    os.close(fd)
    return high


class Chromium:
    """Headless Chromium over the DevTools protocol on a pipe (``--remote-debugging-pipe``: fd 3 in, fd 4 out)."""

    def __init__(self, profile: Path, timeout: float = 30.0):
        self.timeout = timeout
        cmd_r, cmd_w = os.pipe()
        out_r, out_w = os.pipe()
        cmd_r, out_w = _high(cmd_r), _high(out_w)  # above 4 so that 3<&N 4>&M never closes its own target (bash: dash refuses fds >= 10)
        args = [chromium_path(), "--headless", "--no-sandbox", "--disable-gpu", "--no-first-run",
                "--disable-background-networking", "--disable-component-update", "--disable-sync",
                "--disable-extensions", "--mute-audio", "--remote-debugging-pipe", f"--user-data-dir={profile}",
                "about:blank"]
        shell = f'exec "$0" "$@" 3<&{cmd_r} 4>&{out_w} {cmd_r}<&- {out_w}>&-'
        self.proc = subprocess.Popen(["bash", "-c", shell, *args], pass_fds=(cmd_r, out_w),
                                     stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        os.close(cmd_r)
        os.close(out_w)
        self._w, self._r, self._buf, self._id = cmd_w, out_r, b"", 0

    def send(self, method: str, params: dict | None = None, session: str | None = None) -> dict:
        self._id += 1
        msg = {"id": self._id, "method": method, "params": params or {}}
        if session:
            msg["sessionId"] = session
        os.write(self._w, json.dumps(msg).encode() + b"\0")
        deadline = time.monotonic() + self.timeout
        while True:
            while b"\0" in self._buf:
                raw, self._buf = self._buf.split(b"\0", 1)
                reply = json.loads(raw)
                if reply.get("id") == self._id:
                    if "error" in reply:
                        raise RuntimeError(f"{method}: {reply['error']}")
                    return reply["result"]
            left = deadline - time.monotonic()
            if left <= 0 or not select.select([self._r], [], [], left)[0]:
                raise TimeoutError(f"{method}: no answer from Chromium in {self.timeout} s")
            chunk = os.read(self._r, 1 << 20)
            if not chunk:
                raise RuntimeError("Chromium closed the DevTools pipe")
            self._buf += chunk

    def open(self, url: str) -> "Tab":
        target = self.send("Target.createTarget", {"url": url})["targetId"]
        session = self.send("Target.attachToTarget", {"targetId": target, "flatten": True})["sessionId"]
        return Tab(self, session, target)

    def close(self) -> None:
        try:
            self.send("Browser.close")
        except (RuntimeError, TimeoutError, OSError):
            pass
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        os.close(self._w)
        os.close(self._r)


class Tab:
    KEY_CODES = {"ArrowLeft": 37, "ArrowRight": 39, "Enter": 13}

    def __init__(self, browser: Chromium, session: str, target: str):
        self.browser, self.session, self.target = browser, session, target

    def eval(self, expression: str):
        result = self.browser.send("Runtime.evaluate", {"expression": expression, "returnByValue": True}, self.session)
        if "exceptionDetails" in result:
            raise RuntimeError(f"{expression}: {result['exceptionDetails']}")
        return result["result"].get("value")

    def wait_for(self, expression: str, timeout: float = 20.0):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            value = self.eval(expression)
            if value:
                return value
            time.sleep(0.05)
        raise TimeoutError(f"page: {expression} stayed false for {timeout} s")

    def press(self, key: str) -> None:
        """A real key press (DevTools Input events), as a rater's keyboard gives it."""
        code = self.KEY_CODES.get(key, ord(key.upper()) if len(key) == 1 else 0)
        text = {"text": key} if len(key) == 1 else {}
        for kind in ("keyDown", "keyUp"):
            self.browser.send("Input.dispatchKeyEvent", {"type": kind, "key": key, "windowsVirtualKeyCode": code,
                                                         **(text if kind == "keyDown" else {})}, self.session)

    def close(self) -> None:
        self.browser.send("Target.closeTarget", {"targetId": self.target})


@pytest.fixture
def chromium(tmp_path):
    browser = Chromium(tmp_path / "chromium-profile")
    yield browser
    browser.close()
