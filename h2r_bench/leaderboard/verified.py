"""The maintainer's signed record of a verification: ``<board>/verified/<entry>.json``, written by ``leaderboard verify``.

The tier *verified* is decided on the board's side, never by a submission: an entry is verified only when
the board holds a record for its file name that is **signed** with the maintainers' Ed25519 key (checked
against the board's committed ``signing-key.pub``, see ``signing``), whose ``numbers_sha256`` is the digest
of the entry's method, metrics and features as they are now, and which lists the sha256 of each of its
clips' prediction files (the files ``verify`` evaluated). A ``verification`` block inside a submission, an
unsigned report (verify without the key) or a record signed by another key gives no tier.

What the board shows of a verified entry comes from the record, i.e. from what verify saw: exec SR counts as
verified only where verify executed the predictions itself (``exec_sr.executed``); ``baseline`` and
``privileged`` come from the run record's model in the model registry (``model``), never from the
submission's own claim.

    {"format": "h2r-bench.verified", "format_version": 2, "entry": "m__sim-h2r__tiny__h2r.json",
     "tool": "h2r-bench leaderboard verify", "h2r_bench": "0.1.0", "verified_utc": "...",
     "split": "sim-h2r/tiny", "manifest_hash": "sha256:...", "mode": {"claimed": "h2r", "evidence": [...]},
     "model": {"name": "copy-human", "registered": true, "baseline": true, "privileged": false, "rerun": true},
     "numbers_sha256": "sha256:...", "predictions": {clip_id: "sha256:..."},
     "exec_sr": {"executed": true, "exec_sr": 75.0, "exec_progress": 80.2, "estimator": {...},
                 ["submitted_differed": {"exec_progress": {"clips": 2, "largest": 0.46}}]}
                | {"executed": false, "reason": "..."},
     "signature": {"algorithm": "ed25519", "key": "sha256:<public key>", "value": "<base64>"} | null}
"""

from __future__ import annotations

import hashlib
import json
import re
from pathlib import Path
from typing import Any

FORMAT = "h2r-bench.verified"
FORMAT_VERSION = 2  # 2: signed, and the model verify saw (v1 records were unsigned: verify them again)
VERIFIED_DIR = "verified"
_HASH = re.compile(r"^sha256:[0-9a-f]{64}$")


def _canonical(obj: Any) -> str:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), ensure_ascii=False, allow_nan=False)


def record_digest(sub: dict[str, Any]) -> str:
    """sha256 of the submission's method, metrics and features (canonical JSON): what a record binds to."""
    text = _canonical({k: sub.get(k) for k in ("method", "metrics", "features")})
    return "sha256:" + hashlib.sha256(text.encode()).hexdigest()


def rows_digest(sub: dict[str, Any]) -> str:
    """sha256 of the per-clip metric values alone (no name, no diagnostics): the numbers a set of videos gives."""
    rows = [{k: v for k, v in row.items() if k != "diagnostics"} for row in sub["metrics"]["per_clip"]]
    return "sha256:" + hashlib.sha256(_canonical(rows).encode()).hexdigest()


def record_path(board_dir: str | Path, entry: str | Path) -> Path:
    """Where the record of the entry file ``entry`` (its name under ``submissions/``) lives."""
    return Path(board_dir) / VERIFIED_DIR / Path(entry).name


def make_record(entry: str | Path, fields: dict[str, Any], private_key=None) -> dict[str, Any]:
    """The record of ``entry``: ``fields`` in the format above, signed with ``private_key`` (None: unsigned)."""
    from h2r_bench.leaderboard.signing import sign

    record = {"format": FORMAT, "format_version": FORMAT_VERSION, "entry": Path(entry).name, **fields,
              "signature": None}
    if private_key is not None:
        record["signature"] = sign(record, private_key)
    return record


def write_record(board_dir: str | Path, entry: str | Path, record: dict[str, Any]) -> Path:
    """Store ``record`` (from :func:`make_record`) as the board's record of ``entry``."""
    from h2r_bench.atomic import write_json_atomic

    return write_json_atomic(record_path(board_dir, entry), record)


def load_record(board_dir: str | Path | None, entry: str | Path) -> dict[str, Any] | None:
    """The record of ``entry`` as stored (any format; :func:`record_problem` judges it), or None when there is none
    or it is not a JSON object."""
    from h2r_bench import safejson
    from h2r_bench.leaderboard.manifests import resolve_board

    path = record_path(board_dir or resolve_board(None, writes=False), entry)
    if not path.is_file():
        return None
    try:
        record = safejson.load_path(path)
    except (safejson.JSONProblems, OSError):
        return None
    return record if isinstance(record, dict) else None


def record_problem(record: dict[str, Any] | None, sub: dict[str, Any], public_key, entry: str | Path) -> str | None:
    """Why ``record`` does not make ``sub``, the board's file ``entry``, verified (None when it does): no record, an
    old format, an unsigned or badly signed record (``public_key``: the board's, None when it has none), a record of
    another entry or split, a digest of other numbers, a clip without a well-formed prediction hash."""
    from h2r_bench.leaderboard.signing import PUBLIC_KEY_FILE, signature_problem

    if not record:
        return "no record of `h2r-bench leaderboard verify` on the board"
    if record.get("format") != FORMAT or record.get("format_version") != FORMAT_VERSION:
        return (f"the record is format {str(record.get('format'))[:40]} v{str(record.get('format_version'))[:10]}, "
                f"not {FORMAT} v{FORMAT_VERSION}; verify the entry again")
    if public_key is None:
        return f"the board has no {PUBLIC_KEY_FILE}, so no signature can be checked"
    why = signature_problem(record, public_key)
    if why:
        return f"record {why}"
    m = sub["metrics"]
    if record.get("entry") != Path(entry).name or (record.get("split"), record.get("manifest_hash")) != (
            m["split"], m["manifest_hash"]):
        return (f"the record is of {str(record.get('entry'))[:100]} on {str(record.get('split'))[:40]}, not of "
                f"{Path(entry).name} on {m['split']}")
    if record.get("numbers_sha256") != record_digest(sub):
        return "the entry's method, metrics or features changed after verify recorded them (numbers_sha256)"
    hashes = record.get("predictions")
    ids = {row["clip_id"] for row in m["per_clip"]}
    if not (isinstance(hashes, dict) and set(hashes) == ids
            and all(isinstance(h, str) and _HASH.match(h) for h in hashes.values())):
        return "the record does not list one sha256 for each clip's prediction"
    return None


def exec_sr_verified(record: dict[str, Any] | None) -> bool:
    return bool(record) and (record.get("exec_sr") or {}).get("executed") is True


def model_facts(record: dict[str, Any] | None) -> dict[str, bool]:
    """``baseline`` / ``privileged`` as verify saw them (the run record's model in the registry); False if absent."""
    model = (record or {}).get("model") or {}
    return {k: model.get(k) is True for k in ("baseline", "privileged")}
