"""sha256 of the code a cached result depends on, so that a cache entry made by older code is never reused.

``code_digest("h2r_bench.envs", "h2r_bench.policy.execute")`` hashes every file of those packages (their source and
the weights, calibrations and assets they ship; ``__pycache__`` aside) and modules, sorted, with their paths
relative to the package, without importing them. The execution cache keys
every rollout with the digest of the simulator and the controller; ``make board`` stamps every entry with the
digest of what made and scored it.
"""

from __future__ import annotations

import hashlib
import importlib.util
from functools import lru_cache
from pathlib import Path


def _files(name: str) -> list[tuple[str, Path]]:
    """(name relative to the package, path) of every file of module or package ``name``."""
    spec = importlib.util.find_spec(name)
    if spec is None or (spec.origin is None and not spec.submodule_search_locations):
        raise ModuleNotFoundError(f"code_digest: no module or package named {name!r}")
    if spec.submodule_search_locations:  # a package: every file under it (source, weights, assets)
        return sorted((p.relative_to(root).as_posix(), p) for root in map(Path, spec.submodule_search_locations)
                      for p in root.rglob("*") if p.is_file() and "__pycache__" not in p.parts)
    return [(Path(spec.origin).name, Path(spec.origin))]


@lru_cache(maxsize=64)
def code_digest(*names: str) -> str:
    """``sha256:<hex>`` of the source of the named modules and packages (their file names and bytes)."""
    digest = hashlib.sha256()
    for name in names:
        for relative, path in _files(name):
            digest.update(f"{name}:{relative}\n".encode())
            digest.update(path.read_bytes())
    return "sha256:" + digest.hexdigest()
