"""Synthetic boards, manifests and submissions built in tmp_path (no real data needed)."""

from __future__ import annotations

import copy
import hashlib
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from h2r_bench.leaderboard import make_submission, register_manifest, write_submission
from h2r_bench.leaderboard.manifests import SCHEMA_FILE, default_board_dir
from h2r_bench.metrics.bootstrap import bootstrap_ci

SPLIT = "sim-h2r/tiny"
REAL = "h2r/test"  # a registered split without a simulator (the synthetic board gives it 4 clips)
BOOT = {"num_samples": 200, "seed": 0, "level": 0.95, "method": "percentile"}


def fake_hash(text: str) -> str:
    return "sha256:" + hashlib.sha256(text.encode()).hexdigest()


def clip_ids(split: str, n: int) -> list[str]:
    return [f"{split.replace('/', '-')}-{i:06d}" for i in range(n)]


def reference_features(split: str, n: int = 4) -> np.ndarray:
    """The board's reference I3D features of a synthetic split (float32-representable)."""
    rng = np.random.default_rng(int(hashlib.sha256(split.encode()).hexdigest()[:8], 16))
    return (rng.normal(size=(n, 400)) * 3.0 + 1.0).astype(np.float32).astype(np.float64)


def _agg(values: np.ndarray, boot: dict, **extra) -> dict:
    lo, hi = bootstrap_ci(values, num_samples=boot["num_samples"], seed=boot["seed"], level=boot["level"])
    return {"value": float(values.mean()), "ci95": [lo, hi], "n": len(values), **extra}


def build_metrics(
    *,
    split: str = SPLIT,
    n: int = 4,
    model: str = "copy-human",
    mode: str = "h2r",
    seed: int = 0,
    fvd: float | None = 812.4,
    psnr: float | None = None,
    perfect: bool = False,
    boot: dict | None = None,
    trajectory_cm: float | None = None,
    exec_sr: list[float] | None = None,
    exec_progress: list[float] | None = None,
    sim: bool = True,
) -> dict:
    """A metrics.json object whose aggregates are exactly what the per-clip rows give (``sim=False``: a split
    without robot state, trajectory metrics n/a; ``trajectory_cm`` fixes every clip's trajectory error; ``exec_sr``
    and ``exec_progress`` the per-clip execution, progress defaulting to the SR's 0 / 100)."""
    boot = dict(boot or BOOT)
    rng = np.random.default_rng(seed)
    ids = clip_ids(split, n)
    if perfect:
        cols = {"psnr": np.full(n, 100.0), "ssim": np.ones(n), "mse": np.zeros(n), "arm_similarity": np.ones(n),
                "clip_similarity": np.ones(n), "dreamsim_similarity": np.ones(n)}
    else:
        cols = {
            "psnr": rng.uniform(15, 22, n) if psnr is None else np.full(n, float(psnr)),
            "ssim": rng.uniform(0.4, 0.8, n),
            "mse": rng.uniform(0.005, 0.03, n),
            "arm_similarity": rng.uniform(0.5, 0.9, n),
            "clip_similarity": rng.uniform(0.8, 0.95, n),
            "dreamsim_similarity": rng.uniform(0.6, 0.8, n),
        }
    cols["embodiment"] = 100.0 * (cols["arm_similarity"] + cols["clip_similarity"] + cols["dreamsim_similarity"]) / 3
    motion = {"motion_similarity": np.ones(n) if perfect else rng.uniform(0.2, 0.6, n),
              "dynamic_degree": np.ones(n) if perfect else rng.uniform(0.5, 0.9, n)}
    trajectory = {"trajectory_error_cm": np.full(n, 0.6) if perfect else
                  (rng.uniform(2, 12, n) if trajectory_cm is None else np.full(n, float(trajectory_cm))),
                  "trajectory_similarity": rng.uniform(0.0, 0.7, n), "gripper_agreement": rng.uniform(40, 100, n),
                  "no_robot_frames": np.zeros(n)} if sim else {}
    if exec_sr is not None:
        trajectory["exec_sr"] = np.array(exec_sr, dtype=np.float64)
        trajectory["exec_progress"] = np.array(exec_sr if exec_progress is None else exec_progress, dtype=np.float64)
    cols = {**trajectory, **motion, **cols}
    rows = [{"clip_id": cid, **{k: float(v[i]) for k, v in cols.items()}} for i, cid in enumerate(ids)]
    # Generated features: the reference shifted by a constant, so that FVD = |shift|^2 = ``fvd`` exactly.
    ref = reference_features(split, n)
    fake = ref if perfect or not fvd else (ref + np.float32(np.sqrt(fvd / 400.0))).astype(np.float32).astype(np.float64)
    if fvd is None:
        fvd_agg, fvd_report = {"value": None, "reason": "I3D weights not found"}, None
    else:
        import warnings

        from h2r_bench.metrics.fvd import fvd_report as compute

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            report = compute(ref, fake, num_bootstrap=200, seed=boot["seed"], level=boot["level"])
        fvd_agg = {"value": report.value, "ci95": [report.ci_low, report.ci_high], "n": n,
                   "note": "standard FVD: Kinetics-400 I3D logits"}
        fvd_report = report.to_dict()
    return {
        "format": "h2r-bench.metrics",
        "format_version": 2,
        "split": split,
        "manifest_hash": fake_hash(split),
        "model": {"name": model, "description": f"{model} baseline", "weights": None, "config": {}, "oracle": perfect},
        "mode": mode,
        "protocol": {"num_frames": 41, "fps": 8, "width": 416, "height": 224},
        "num_clips": n,
        "per_clip": rows,
        "aggregates": {
            **{k: _agg(cols[k], boot) for k in (*trajectory, *motion)},
            **({} if sim else {k: {"value": None, "reason": "trajectory metrics need recorded robot state: not a sim split"}
                               for k in ("trajectory_error_cm", "trajectory_similarity", "gripper_agreement",
                                         "no_robot_frames")}),
            "psnr": _agg(cols["psnr"], boot),
            "ssim": _agg(cols["ssim"], boot),
            "mse": _agg(cols["mse"], boot),
            "fvd": fvd_agg,
            "embodiment": _agg(cols["embodiment"], boot, components=["arm_similarity", "clip_similarity", "dreamsim_similarity"],
                               unavailable={"human_score": "no --human-scores file given"}),
            "sr": None,
            "arm_similarity": _agg(cols["arm_similarity"], boot),
            "clip_similarity": _agg(cols["clip_similarity"], boot),
            "dreamsim_similarity": _agg(cols["dreamsim_similarity"], boot),
            "human_score": {"value": None, "reason": "no human score file given"},
        },
        "bootstrap": {**boot, "fvd_num_samples": 200},
        "psnr_cap_db": 100.0,
        "embodiment_status": {"human_score": {"available": False, "reason": "no human score file given"}},
        **({} if fvd_report is None else {"fvd": fvd_report}),
        "environment": {"h2r_bench": "0.1.0", "python": "3.12.1", "torch": "2.11.0", "device": "cpu", "world_size": 1,
                        "platform": "Linux-x86_64", "packages": {"numpy": "2.2.6", "lerobot": "0.6.1"}},
        "created_utc": "2026-12-12T06:00:00Z",
        "run": {"model": model, "split": split, "manifest_hash": fake_hash(split), "mode": mode, "seed": 0,
                "limit": None, "batch_size": 1, "world_size": 1},
        "_features": {"generated": fake.astype(np.float32), "reference": ref.astype(np.float32)},
    }


def build_submission(name: str | None = None, *, baseline: bool = True, url: str | None = None, **kw) -> dict:
    metrics = build_metrics(**kw)
    return make_submission(metrics, {"name": name or metrics["model"]["name"], "description": "synthetic",
                                     "url": url, "baseline": baseline})


@pytest.fixture
def board(tmp_path) -> Path:
    """A leaderboard folder with the repository's schema, manifests for two tiny splits and the public half of a
    throw-away signing key (its private half: the ``board_key`` fixture, kept outside the board)."""
    from h2r_bench.leaderboard.signing import PUBLIC_KEY_FILE, new_key_pair

    root = tmp_path / "board"
    (root / "submissions").mkdir(parents=True)
    shutil.copy(default_board_dir() / SCHEMA_FILE, root / SCHEMA_FILE)
    for split in (SPLIT, "sim-epic/tiny", REAL):
        register_manifest(split, fake_hash(split), clip_ids(split, 4), root, features=reference_features(split))
    private, public = new_key_pair()
    (root / PUBLIC_KEY_FILE).write_bytes(public)
    (tmp_path / "keys").mkdir()
    (tmp_path / "keys" / "board.pem").write_bytes(private)
    return root


@pytest.fixture
def board_key_path(board) -> Path:
    """The private key file of the board's throw-away key pair (outside the board folder)."""
    return board.parent / "keys" / "board.pem"


@pytest.fixture
def board_key(board_key_path):
    from h2r_bench.leaderboard.signing import load_private_key

    return load_private_key(board_key_path)


def record_fields(sub: dict, tag: str = "a", executed: bool = False, **extra) -> dict:
    """The fields of a verify record of ``sub`` (prediction hashes made of ``tag``), as verify would write them."""
    from h2r_bench.leaderboard.verified import record_digest

    m = sub["metrics"]
    return {"split": m["split"], "manifest_hash": m["manifest_hash"],
            "mode": {"claimed": m["mode"], "evidence": []},
            "model": {"name": m["model"]["name"], "registered": True, "baseline": False, "privileged": False,
                      "rerun": False},
            "numbers_sha256": record_digest(sub),
            "predictions": {r["clip_id"]: "sha256:" + (tag * 64)[:64] for r in m["per_clip"]},
            "exec_sr": {"executed": executed, "reason": "test"}, **extra}


@pytest.fixture
def sign(board, board_key):
    """sign(entry_path, fields, key=None) writes the board's record of ``entry_path``, signed with the board's key
    (or ``key``; ``key=False``: unsigned)."""
    from h2r_bench.leaderboard.verified import make_record, write_record

    def _sign(entry: Path, fields: dict, key=None) -> Path:
        key = board_key if key is None else (None if key is False else key)
        return write_record(board, entry, make_record(entry, fields, key))

    return _sign


@pytest.fixture
def submission() -> dict:
    return build_submission()


@pytest.fixture
def put(board):
    """put(sub, name) writes a submission into the board's submissions/ and returns its path."""

    def _put(sub: dict, name: str = "sub.json") -> Path:
        return write_submission(copy.deepcopy(sub), board / "submissions" / name)

    return _put


def write_raw(path: Path, text: str | bytes) -> Path:
    path.write_bytes(text.encode() if isinstance(text, str) else text)
    return path


def dumps(obj) -> str:
    return json.dumps(obj, allow_nan=True)


@pytest.fixture
def synth():
    """The helpers above, as a fixture (test modules do not import conftest)."""
    from types import SimpleNamespace

    return SimpleNamespace(SPLIT=SPLIT, REAL=REAL, BOOT=BOOT, fake_hash=fake_hash, clip_ids=clip_ids, metrics=build_metrics,
                           reference_features=reference_features, record_fields=record_fields,
                           submission=build_submission, write_raw=write_raw, dumps=dumps)
