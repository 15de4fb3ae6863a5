"""Atomic file writes, the clean-up of what killed writers leave behind, and a lock on a folder.

* ``write_text_atomic``: a temporary file in the same folder (``.<name>.tmp-<pid>-<random>``),
  flushed and fsynced, given the permissions the umask allows (not ``mkstemp``'s 0600), then
  renamed: a reader sees the old file or the new one, never half of one, even after ``kill -9``.
* ``clean_stale``: removes ``.<name>.tmp-<pid>...`` / ``.<name>.old-<pid>`` files and folders whose
  process is gone (what a killed run, conversion or ``build-sim`` left behind).
* ``FolderLock``: an advisory ``flock`` on ``<folder>/.h2r-bench.lock``; the kernel drops it when the
  holder dies, so a killed run never blocks the next, and a refusal names the live holder.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import socket
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from h2r_bench.errors import FolderBusyError

LOCK_FILE = ".h2r-bench.lock"
_STALE = re.compile(r"^\..+\.(?:tmp|old)-(\d+)(?:-[A-Za-z0-9_]+)?(?:\.tmp)?$")


def current_umask() -> int:
    """The process umask, read without changing it where Linux allows (``/proc/self/status``)."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def write_text_atomic(path: str | Path, text: str) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.tmp-{os.getpid()}-", dir=path.parent)
    try:
        os.fchmod(fd, 0o666 & ~current_umask())
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def write_json_atomic(path: str | Path, obj: Any) -> Path:
    """``obj`` as indented UTF-8 JSON; NaN and Infinity are refused (ValueError) before anything is written."""
    return write_text_atomic(path, json.dumps(obj, indent=2, ensure_ascii=False, allow_nan=False) + "\n")


def pid_alive(pid: int) -> bool:
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's live process
        return True
    return True


def clean_stale(folder: str | Path) -> list[Path]:
    """Remove the temporary files/folders of dead processes directly inside ``folder``; return them."""
    folder = Path(folder)
    removed: list[Path] = []
    if not folder.is_dir():
        return removed
    for entry in folder.iterdir():
        match = _STALE.match(entry.name)
        if not match or int(match.group(1)) == os.getpid() or pid_alive(int(match.group(1))):
            continue
        if entry.is_dir() and not entry.is_symlink():
            shutil.rmtree(entry, ignore_errors=True)
        else:
            entry.unlink(missing_ok=True)
        removed.append(entry)
    return removed


class FolderLock:
    """``with FolderLock(out, "run"):`` -- one writer per folder; a second one is refused with the holder."""

    def __init__(self, folder: str | Path, what: str):
        self.folder = Path(folder)
        self.what = what
        self._fd: int | None = None

    def __enter__(self) -> FolderLock:
        import fcntl

        self.folder.mkdir(parents=True, exist_ok=True)
        path = self.folder / LOCK_FILE
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = _read_holder(fd)
            os.close(fd)
            raise FolderBusyError(f"{self.folder}: in use by {holder}; wait for it to finish or choose another --out") from None
        from h2r_bench.text import redact_urls  # a command line may carry user:token@ or ?token= in a URL

        record = {"pid": os.getpid(), "host": socket.gethostname(), "what": self.what,
                  "command": redact_urls(" ".join(sys.argv))[:300],
                  "since": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
        os.ftruncate(fd, 0)
        os.pwrite(fd, json.dumps(record).encode(), 0)
        self._fd = fd
        return self

    def __exit__(self, *exc) -> None:
        if self._fd is not None:
            os.close(self._fd)  # closing drops the flock
            self._fd = None


def _read_holder(fd: int) -> str:
    try:
        record = json.loads(os.pread(fd, 4096, 0) or b"{}")
        return (f"{record.get('what', 'a process')} (pid {record.get('pid')} on {record.get('host')}, "
                f"since {record.get('since')}: {record.get('command', '')})")
    except (OSError, ValueError):
        return "another process"
