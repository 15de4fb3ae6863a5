"""``metrics.json`` (one run's numbers) and its per-clip rows: write / load in matched pairs.

The per-clip rows also go to ``per_clip.jsonl`` beside the summary, one record per clip, so a
reader can stream them without parsing the aggregate.
"""

from __future__ import annotations

import json
import math
import platform
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any

from h2r_bench.atomic import write_json_atomic, write_text_atomic
from h2r_bench.errors import H2RError
from h2r_bench.kernels import cpu_kernels

METRICS_FILE = "metrics.json"
PER_CLIP_FILE = "per_clip.jsonl"
FORMAT = "h2r-bench.metrics"
FORMAT_VERSION = 2  # 2: motion and trajectory metrics, floors
_PACKAGES = ("h2r-bench", "torch", "torchmetrics", "lerobot", "av", "numpy", "scipy", "transformers")


def environment(device: str, world_size: int) -> dict[str, Any]:
    """Package versions and device, recorded with every result."""
    versions = {}
    for name in _PACKAGES:
        try:
            versions[name] = version(name)
        except PackageNotFoundError:
            versions[name] = None
    return {"h2r_bench": versions.pop("h2r-bench"), "python": platform.python_version(), "torch": versions.pop("torch"),
            "device": device, "world_size": world_size, "platform": platform.platform(),
            "cpu_kernels": cpu_kernels(), "packages": versions}


def _finite(obj: Any, where: str = "metrics") -> None:
    if isinstance(obj, float) and not math.isfinite(obj):
        raise ValueError(f"{where}: {obj} is not a finite number (JSON results never hold NaN or inf)")
    if isinstance(obj, dict):
        for k, v in obj.items():
            _finite(v, f"{where}.{k}")
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            _finite(v, f"{where}[{i}]")


def write_metrics(result: dict[str, Any], out_dir: Path) -> Path:
    """Write ``metrics.json`` and ``per_clip.jsonl``; keys starting with ``_`` (the evaluator's
    in-memory ``_features``) are not written."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    result = {k: v for k, v in result.items() if not k.startswith("_")}
    _finite(result)
    write_text_atomic(out_dir / PER_CLIP_FILE, "".join(json.dumps(row, allow_nan=False) + "\n" for row in result["per_clip"]))
    path = out_dir / METRICS_FILE
    write_json_atomic(path, result)
    return path


def load_metrics(out_dir: Path) -> dict[str, Any]:
    path = Path(out_dir) / METRICS_FILE
    if not path.is_file():
        raise H2RError(f"{path}: no metrics here; run `h2r-bench eval` or `h2r-bench run` first")
    try:
        result = json.loads(path.read_text())
    except json.JSONDecodeError as err:
        raise H2RError(f"{path}: not valid JSON ({err})") from err
    if result.get("format") != FORMAT:
        raise H2RError(f"{path}: format {result.get('format')!r}, expected {FORMAT!r}")
    return result
