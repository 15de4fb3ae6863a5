"""Argument checks that run before any work: a bad number or an unusable ``--out`` is one line, exit 2.

Each check raises ``ArgumentError`` (an ``H2RError``) naming the argument, what was received and
what is accepted, so nothing is generated, evaluated or written first.
"""

from __future__ import annotations

import os
from pathlib import Path

from h2r_bench.errors import ArgumentError

MAX_BOOTSTRAP = 10_000  # the submission schema's bound; more only costs time
MIN_FVD_CLIPS = 2  # a covariance needs two clips: FVD is n/a (with this reason) below


def at_least(name: str, value: int | None, minimum: int, *, maximum: int | None = None, why: str = "") -> None:
    """``value`` is None (not given) or an integer in ``[minimum, maximum]``."""
    if value is None:
        return
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum or (maximum is not None and value > maximum):
        bound = f"an integer >= {minimum}" if maximum is None else f"an integer in [{minimum}, {maximum}]"
        raise ArgumentError(f"{name} must be {bound}{why}, got {value!r}")


def writable_folder(path: str | Path, name: str = "--out") -> Path:
    """``path`` is a folder or can be created as one, and this process may write there.

    Asks the OS (``access``), so a read-only mount (EROFS) is caught as well as missing permission.
    """
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise ArgumentError(f"{name} {path}: is a file, not a folder; choose a folder")
    probe = path
    while not probe.exists():
        if probe.parent == probe:
            break
        probe = probe.parent
    if not probe.is_dir():
        raise ArgumentError(f"{name} {path}: {probe} is a file, not a folder")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise ArgumentError(f"{name} {path}: {probe} is not writable (permissions or a read-only mount); "
                            "choose another folder")
    return path
