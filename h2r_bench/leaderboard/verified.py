"""The maintainer's record of a verification: ``<board>/verified/<entry>.json``, written by ``leaderboard verify``.

The tier *verified* is decided on the board's side, never by a submission: an entry is verified only
when the board holds a record for its file name whose ``numbers_sha256`` is the digest of the entry's
method, metrics and features as they are now, and which lists the sha256 of each of its clips'
prediction files (the files ``verify`` evaluated). A ``verification`` block inside a submission gives no
tier. exec SR counts as verified only where ``verify`` ran the predictions again in the simulator and
got the submission's per-clip successes (``exec_sr.re_executed``); else the board shows it as
self-reported.

    {"format": "h2r-bench.verified", "format_version": 1, "entry": "m__sim-h2r__tiny__h2r.json",
     "tool": "h2r-bench leaderboard verify", "h2r_bench": "0.1.0", "verified_utc": "...",
     "split": "sim-h2r/tiny", "manifest_hash": "sha256:...", "mode": {"claimed": "h2r", "evidence": [...]},
     "numbers_sha256": "sha256:...", "predictions": {clip_id: "sha256:..."},
     "exec_sr": {"re_executed": true, "value": 75.0, "estimator": {...}} | {"re_executed": false, "reason": "..."}}
"""

from __future__ import annotations

import hashlib
import json
import re
from pathlib import Path
from typing import Any

FORMAT = "h2r-bench.verified"
FORMAT_VERSION = 1
VERIFIED_DIR = "verified"
_HASH = re.compile(r"^sha256:[0-9a-f]{64}$")


def record_digest(sub: dict[str, Any]) -> str:
    """sha256 of the submission's method, metrics and features (canonical JSON): what a record binds to."""
    text = json.dumps({k: sub.get(k) for k in ("method", "metrics", "features")}, sort_keys=True,
                      separators=(",", ":"), ensure_ascii=False, allow_nan=False)
    return "sha256:" + hashlib.sha256(text.encode()).hexdigest()


def record_path(board_dir: str | Path, entry: str | Path) -> Path:
    """Where the record of the entry file ``entry`` (its name under ``submissions/``) lives."""
    return Path(board_dir) / VERIFIED_DIR / Path(entry).name


def write_record(board_dir: str | Path, entry: str | Path, record: dict[str, Any]) -> Path:
    from h2r_bench.atomic import write_json_atomic

    return write_json_atomic(record_path(board_dir, entry), {"format": FORMAT, "format_version": FORMAT_VERSION,
                                                             "entry": Path(entry).name, **record})


def load_record(board_dir: str | Path | None, entry: str | Path) -> dict[str, Any] | None:
    """The record of ``entry``, or None when there is none or it is not a well-formed record."""
    from h2r_bench import safejson
    from h2r_bench.leaderboard.manifests import resolve_board

    path = record_path(board_dir or resolve_board(None, writes=False), entry)
    if not path.is_file():
        return None
    try:
        record = safejson.load_path(path)
    except (safejson.JSONProblems, OSError):
        return None
    if not isinstance(record, dict) or record.get("format") != FORMAT or record.get("format_version") != FORMAT_VERSION:
        return None
    return record


def matches(record: dict[str, Any] | None, sub: dict[str, Any]) -> bool:
    """The record verified exactly this submission: its digest, and a hash for each of its clips."""
    if not record or record.get("numbers_sha256") != record_digest(sub):
        return False
    hashes = record.get("predictions")
    ids = {row["clip_id"] for row in sub["metrics"]["per_clip"]}
    return (isinstance(hashes, dict) and set(hashes) == ids
            and all(isinstance(h, str) and _HASH.match(h) for h in hashes.values()))


def exec_sr_verified(record: dict[str, Any] | None) -> bool:
    return bool(record) and (record.get("exec_sr") or {}).get("re_executed") is True
