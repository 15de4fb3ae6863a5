"""Which CPU kernels torch and numpy run: pinned, so the same videos give the same numbers on every x86 machine.

torch (ATen's elementwise ops, reductions, batch norm) and numpy (exp, sin, ...) pick their vectorised CPU
kernels for the widest instruction set the CPU has, and AVX-512 kernels round differently from AVX2 ones. The pose
estimator's read of a video moved by ~1e-5 relative between the AVX2 machine that made the board and an AVX-512 one,
and the controller that follows the read turned that into other physical outcomes: the ground truth's exec SR on
sim-epic/seen was 68.0 there and 72.0 here, from the same files. With torch pinned to AVX2 the AVX-512 machine read
the board's trajectories bit for bit; with numpy pinned too, its nDTW as well (docs/metrics.md, "Reproducibility
across machines").

:func:`pin_cpu_kernels` sets both libraries' switches; the command line (``h2r-bench``, ``python -m
h2r_bench.cli``: :func:`h2r_bench.cli.main.console_main`) calls it first, and since numpy fixes its choice when it
is imported, starts itself once more where that changed anything. Importing h2r-bench sets nothing. A value the
user set stays, and every ``metrics.json`` records the kernels that ran (:func:`cpu_kernels`).
"""

from __future__ import annotations

import os
import platform
import sys
from pathlib import Path

TORCH = "ATEN_CPU_CAPABILITY"
NUMPY = "NPY_DISABLE_CPU_FEATURES"
# AVX2: what every x86-64 server of the last decade has. numpy ignores names it does not dispatch to.
PINS = {TORCH: "avx2", NUMPY: "AVX512F AVX512CD AVX512_KNL AVX512_KNM AVX512_SKX AVX512_CLX AVX512_CNL AVX512_ICL "
                              "AVX512_SPR AVX512FP16"}


def _numpy_cpu() -> tuple[list[str], dict[str, bool]] | None:
    """numpy's dispatch targets (narrowest first) and what this CPU and the switches allow; None where numpy moved
    these private tables."""
    try:
        from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__
    except ImportError:
        return None
    return list(__cpu_dispatch__), dict(__cpu_features__)


def _has_avx2() -> bool:
    """An x86 CPU with AVX2 and FMA, as numpy's CPU detection (any OS) or else /proc/cpuinfo says."""
    if platform.machine().lower() not in ("x86_64", "amd64"):
        return False
    if (found := _numpy_cpu()) is not None:
        return bool(found[1].get("AVX2") and found[1].get("FMA3"))
    try:
        flags = next(line for line in Path("/proc/cpuinfo").read_text().splitlines() if line.startswith("flags"))
    except (OSError, StopIteration):
        return False
    return {"avx2", "fma"} <= set(flags.split())


def pin_cpu_kernels() -> list[str]:
    """Set each of :data:`PINS` that is not set already, on an x86 CPU with AVX2 (others keep the libraries'
    choice); returns the names set now. torch reads its switch at its first CPU kernel, numpy at its import."""
    if not _has_avx2():
        return []
    now = [name for name in PINS if name not in os.environ]
    os.environ.update({name: PINS[name] for name in now})
    return now


def restart_needed(set_now: list[str]) -> bool:
    """Whether this process must start again for what :func:`pin_cpu_kernels` just set (numpy was imported)."""
    return NUMPY in set_now and "numpy" in sys.modules


def cpu_kernels() -> dict[str, str]:
    """The widest instruction set each library dispatches to in this process (``{"torch": "AVX2", "numpy": ...}``)."""
    import numpy as np
    import torch

    if (found := _numpy_cpu()) is None:  # say so rather than guess
        numpy_top = f"unknown (numpy {np.__version__})"
    else:
        on = [name for name in found[0] if found[1].get(name)]
        numpy_top = on[-1] if on else "baseline"
    return {"torch": torch.backends.cpu.get_cpu_capability(), "numpy": numpy_top}
