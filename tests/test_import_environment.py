"""issue 30: importing h2r-bench changes no environment variable (it used to set HF_HUB_OFFLINE=1, SVT_LOG and
HF_DATASETS_DISABLE_PROGRESS_BARS, turning huggingface_hub offline for the host program)."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

# Run in a fresh interpreter without the variables the test suite itself sets (tests/conftest.py sets HF_HUB_OFFLINE).
_CLEAN = {k: v for k, v in os.environ.items() if k not in ("HF_HUB_OFFLINE", "SVT_LOG", "HF_DATASETS_DISABLE_PROGRESS_BARS")}

# Imports `modules`, then prints the environment variables that changed and the third-party top-level modules loaded.
_PROBE = """
import json, os, sys
before = dict(os.environ)
import importlib
for name in sys.argv[1].split(","):
    importlib.import_module(name)
changed = {k: os.environ.get(k) for k in set(before) | set(os.environ) if before.get(k) != os.environ.get(k)}
third = sorted({m.split(".")[0] for m in sys.modules} - set(sys.builtin_module_names) - set(sys.stdlib_module_names)
               - {"h2r_bench"} - {m for m in sys.modules if m.startswith("_")})
print(json.dumps({"changed": changed, "third_party": third}))
"""


def _probe(modules: list[str]) -> dict:
    done = subprocess.run([sys.executable, "-c", _PROBE, ",".join(modules)], capture_output=True, text=True,
                          env=_CLEAN, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    return json.loads(done.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("module", ["h2r_bench", "h2r_bench.dataset.loader"])
def test_importing_h2r_bench_leaves_the_environment_as_it_was(module):
    """Whatever changes is a third-party package's own doing on its import (opencv-python's cv2 sets QT_* and
    LD_LIBRARY_PATH): the same change as importing those packages alone, and no HF_HUB_OFFLINE."""
    ours = _probe([module])
    assert "HF_HUB_OFFLINE" not in ours["changed"], ours["changed"]
    alone = _probe(ours["third_party"])
    assert ours["changed"] == alone["changed"], {k: v for k, v in ours["changed"].items() if k not in alone["changed"]}
