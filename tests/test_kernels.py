"""The command line pins the CPU kernels torch and numpy run, so a board made on one x86 machine is remade on another."""

import importlib
import json
import os
import subprocess
import sys

import pytest

from h2r_bench import kernels


def test_the_pin_sets_avx2_where_the_cpu_has_it_and_keeps_a_value_the_user_set(monkeypatch):
    for name in kernels.PINS:
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setattr(kernels, "_has_avx2", lambda: True)
    assert kernels.pin_cpu_kernels() == [kernels.TORCH, kernels.NUMPY]
    assert os.environ[kernels.TORCH] == "avx2" and "AVX512F" in os.environ[kernels.NUMPY].split()
    monkeypatch.setenv(kernels.TORCH, "avx512")  # the user's choice: kept (and recorded in metrics.json)
    monkeypatch.delenv(kernels.NUMPY)
    assert kernels.pin_cpu_kernels() == [kernels.NUMPY] and os.environ[kernels.TORCH] == "avx512"
    assert kernels.restart_needed([kernels.NUMPY])  # numpy is imported here: only a new process can pin it
    for name in kernels.PINS:
        monkeypatch.delenv(name)
    monkeypatch.setattr(kernels, "_has_avx2", lambda: False)  # an ARM or an old x86 CPU: the libraries' own choice
    assert kernels.pin_cpu_kernels() == [] and not any(name in os.environ for name in kernels.PINS)


def test_the_command_line_starts_again_pinned_where_the_pin_changed_anything(monkeypatch):
    cli = importlib.import_module("h2r_bench.cli.main")  # the module (h2r_bench.cli.main is also the function)

    for name in kernels.PINS:
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setattr(kernels, "_has_avx2", lambda: True)
    monkeypatch.setattr(sys, "argv", ["h2r-bench", "splits", "--json"])
    started = []

    def execv(path, args):
        started.append((path, args, {name: os.environ.get(name) for name in kernels.PINS}))
        raise SystemExit(0)

    monkeypatch.setattr(os, "execv", execv)
    with pytest.raises(SystemExit):
        cli.console_main()
    assert started == [(sys.executable, [sys.executable, "-m", "h2r_bench.cli", "splits", "--json"], kernels.PINS)]
    started.clear()  # the new process finds the switches set: it runs the verb, no third start
    monkeypatch.setattr(cli, "main", lambda: 0)
    assert cli.console_main() == 0 and started == []


@pytest.mark.skipif(not kernels._has_avx2(), reason="the pins apply to x86 CPUs with AVX2 only")
def test_a_pinned_process_runs_avx2_kernels_in_both_libraries():
    code = "import json; from h2r_bench.kernels import cpu_kernels; print(json.dumps(cpu_kernels()))"
    env = {**os.environ, **kernels.PINS}
    done = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout.splitlines()[-1]) == {"torch": "AVX2", "numpy": "AVX2"}


def test_every_metrics_json_records_the_kernels_that_made_it():
    from h2r_bench.results import environment

    assert environment("cpu", 1)["cpu_kernels"] == kernels.cpu_kernels()
