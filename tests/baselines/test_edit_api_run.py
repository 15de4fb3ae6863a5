"""``h2r-bench run --model edit-api`` on sim-h2r/tiny (hi2r) against the mock with faults: stop, list, resume."""

from __future__ import annotations

import json
import logging
from pathlib import Path

import pytest

from h2r_bench.baselines.edit_api.mock import MockConfig, MockServer
from h2r_bench.cli.main import main
from h2r_bench.leaderboard.validate import validate_file

KEY = "sk-run-4b1d0c2e-NEVER-WRITTEN"


@pytest.mark.slow
def test_edit_api_run_with_faults_resumes_and_never_writes_the_key(tmp_path, monkeypatch, capsys, caplog):
    monkeypatch.setenv("H2R_EDIT_API_KEY", KEY)
    caplog.set_level(logging.DEBUG)
    server = MockServer(MockConfig(key=KEY, fail_rate=0.5, seed=3))  # seed 3: 2 of 4 clips fail with one retry
    server.start()
    out = tmp_path / "run"
    argv = ["run", "--model", "edit-api", "--mode", "hi2r", "--split", "sim-h2r/tiny", "--out", str(out),
            "--no-progress", "--model-arg", f"endpoint={server.url}", "--model-arg", "retries=1", "--model-arg", "backoff=0",
            "--model-arg", "poll_interval=0.02", "--model-arg", f"cache={tmp_path / 'jobs'}"]
    try:
        assert main(argv) == 2  # some clips failed: listed, the others kept
        err = capsys.readouterr().err
        failed = [line.split(":")[0].strip(" -") for line in err.splitlines() if line.startswith("  - ")]
        saved = sorted(p.stem for p in (out / "predictions").glob("*.mp4"))
        assert 0 < len(failed) < 4 and len(failed) + len(saved) == 4, err
        assert "--resume" in err and KEY not in err
        jobs_before = len(server.state.jobs)

        server.state.config.fail_rate = 0.0
        assert main(argv + ["--resume"]) == 0
    finally:
        server.shutdown()
        server.server_close()
    assert jobs_before <= 4 and len(server.state.jobs) == 4  # one job per clip: saved clips were not submitted
    # again, and a job the first run ordered but could not fetch was polled on --resume, not ordered twice
    metrics = json.loads((out / "metrics.json").read_text())
    rows = [json.loads(line) for line in (out / "per_clip.jsonl").read_text().splitlines()]
    assert len(rows) == 4 and all({"latency_s", "cost", "requests"} <= set(r["diagnostics"]) for r in rows)
    assert metrics["diagnostics"]["cost"]["sum"] == pytest.approx(4 * 0.05)
    assert metrics["model"]["privileged"] is False and metrics["mode"] == "hi2r"
    validate_file(out / "submission.json")
    for path in out.rglob("*"):
        if path.is_file():
            assert KEY.encode() not in path.read_bytes(), path
    assert KEY not in caplog.text and KEY not in capsys.readouterr().out
