"""Every script in benchmarks/ runs at its smallest setting (issue 22), so a changed API breaks a test first.

Each is run as a user runs it (a fresh process, the command of its docstring) on the shipped tiny splits;
only that it finishes (exit 0) is checked here, never its figures. ``SMOKE`` must name every script.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
TINY = ["--split", "sim-h2r/tiny"]

# script -> its smallest setting ({tmp}: a fresh folder)
SMOKE: dict[str, list[str]] = {
    "bench_env.py": ["--clips", "1"],
    "bench_eval.py": [*TINY, "--clips", "2", "--phases", "cold", "--workdir", "{tmp}"],
    "bench_fvd.py": ["--clips", "2", "--frames", "16", "--bootstrap", "10", "--threads", "1", "--workdir", "{tmp}"],
    "bench_loader.py": ["--clips", "1", "--getitem-frames", "2", "--repeats", "1"],
    "bench_masquerade.py": ["--limit", "1"],
    "bench_mitty.py": ["--clips", "1", "--steps", "1"],
    "bench_mitty_codec.py": [*TINY, "--limit", "1", "--out", "{tmp}"],
    "bench_mitty_gpu.py": ["--tiny", "--steps", "1"],
    "bench_sim_render.py": ["--clips", "1"],
    "counted_clips.py": [*TINY, "--clips", "2"],
    "controller_tolerance.py": [*TINY, "--tasks", "pick_place", "--clips", "1", "--offsets", "0,0,0"],
    "env_consistency.py": ["--clips", "1"],
    "estimator_parts.py": [*TINY, "--clips", "1", "--tasks", "pick_place", "--variants", "NNN"],
    "kernel_reads.py": [*TINY, "--board", str(REPO / "leaderboard")],
    "lossy_upload.py": ["--entry", "copy-human__sim-h2r__tiny__h2r", "--board", "{tmp}/board", "--out", "{tmp}/out",
                        "--clips", "2", "--crf", "28"],
    "follow_tolerance.py": ["--split", "sim-h2r/tiny", "--clips", "1"],
    "masquerade_depth.py": [*TINY, "--limit", "1"],
    "masquerade_stages.py": [*TINY, "--limit", "1"],
    "mitty_denoiser.py": ["--steps", "1"],
    "mode_threshold.py": ["--copies-only", "--runs", "{tmp}"],
    "mitty_sampler.py": ["--weights", "baselines/mitty/weights", "--split", "sim-h2r/tiny", "--limit", "2", "--steps", "1",
                         "--modes", "h2r", "--out", "{tmp}"],
}


def test_every_benchmark_script_has_a_smoke_setting():
    assert sorted(SMOKE) == sorted(p.name for p in (REPO / "benchmarks").glob("*.py"))


@pytest.mark.slow
@pytest.mark.parametrize("script", sorted(SMOKE))
def test_benchmark_runs_at_its_smallest_setting(script, tmp_path):
    args = [a.replace("{tmp}", str(tmp_path / "work")) for a in SMOKE[script]]
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    done = subprocess.run([sys.executable, str(REPO / "benchmarks" / script), *args], capture_output=True, text=True,
                          timeout=900, cwd=tmp_path, env=env)
    assert done.returncode == 0, f"{script} {' '.join(args)}:\n{done.stdout[-1500:]}\n{done.stderr[-3000:]}"
