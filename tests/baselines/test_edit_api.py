"""edit-api against the loopback mock: the protocol, retries, cache, safety of the key, the returned video's checks."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

from h2r_bench.baselines.edit_api.http import HttpClient
from h2r_bench.baselines.edit_api.mock import MockConfig, MockServer, deterministic_edit
from h2r_bench.baselines.edit_api.profiles import PROFILES
from h2r_bench.dataset.loader import PairedClipLoader
from h2r_bench.errors import ClipsFailedError, EditAPIError, ModelError
from h2r_bench.models import ModelInput, load_model

TINY = Path(__file__).parents[2] / "h2r_bench" / "data" / "sim-h2r" / "tiny"
KEY = "sk-test-7f3c9a1e-DO-NOT-LEAK"
FAST = {"poll_interval": 0.02, "backoff": 0.0, "timeout": 20, "job_timeout": 60}


@pytest.fixture
def mock(request):
    servers = []

    def start(**kw) -> MockServer:
        server = MockServer(MockConfig(**kw))
        server.start()
        servers.append(server)
        return server

    yield start
    for server in servers:
        server.shutdown()
        server.server_close()


@pytest.fixture(scope="module")
def batch():
    loader = PairedClipLoader(TINY, batch_size=2, clip_ids=None, with_labels=True)
    b = next(iter(loader))
    return b


@pytest.fixture(autouse=True)
def key_and_cache(monkeypatch, tmp_path):
    monkeypatch.setenv("H2R_EDIT_API_KEY", KEY)
    monkeypatch.setenv("H2R_BENCH_CACHE", str(tmp_path / "cache"))


def inputs_of(batch, privileged=False) -> ModelInput:
    return ModelInput.from_batch(batch, "hi2r", [0] * len(batch), with_privileged=privileged)


def test_masked_edit_is_the_reference_pasted_through_the_robot_mask(mock, batch):
    server = mock(key=KEY)
    model = load_model("edit-api-masked", endpoint=server.url, cache="off", **FAST)
    inputs = inputs_of(batch, privileged=True)
    out = model.generate(inputs).numpy()
    assert out.shape == (2, 41, 224, 416, 3) and out.dtype == np.uint8
    human, first = batch.human.numpy(), batch.first_robot_frame.numpy()
    mask = np.asarray(batch.labels[0]["robot_mask"])
    want = deterministic_edit(human[0], first[0], mask)
    # through two lossy H.264 round trips: close to the expected edit, far from the human video where the mask is
    assert np.abs(out[0].astype(int) - want).mean() < 6
    assert np.abs(out[0].astype(int) - human[0])[mask].mean() > 3 * np.abs(out[0].astype(int) - want)[mask].mean()
    d = model.diagnostics(batch.clip_ids[0])
    assert d["cached"] == 0 and d["cost"] == pytest.approx(0.05) and d["latency_s"] > 0 and d["requests"] >= 3
    assert all(e["auth"] for e in server.state.log if e["path"].startswith("/jobs"))
    assert model.info()["privileged"] is True


def test_robot_mask_needs_the_privileged_name_and_options_are_checked():
    with pytest.raises(ModelError, match="edit-api-masked"):
        load_model("edit-api", mask="robot")
    with pytest.raises(ModelError, match="unknown option 'api_key'"):
        load_model("edit-api", api_key=KEY)
    with pytest.raises(ModelError, match=r"\{task\}"):
        load_model("edit-api", prompt="no placeholder")
    # mask=hand runs Masquerade's segment stage: a video without a hand gives an empty mask, not an error
    mask = load_model("edit-api", mask="hand", cache="off")._mask(None, 0, np.zeros((41, 224, 416, 3), np.uint8))
    assert mask.shape == (41, 224, 416) and not mask.any()


def test_faults_are_retried_and_the_cache_never_pays_twice(mock, batch):
    server = mock(key=KEY, fail_rate=0.4, latency=0.1, seed=3)
    model = load_model("edit-api", endpoint=server.url, retries=8, **FAST)
    first = model.generate(inputs_of(batch)).numpy()
    jobs = len(server.state.jobs)
    assert jobs == 2
    assert sum(model.diagnostics(c)["requests"] for c in batch.clip_ids) > 2 * 3  # some retries happened
    again = load_model("edit-api", endpoint=server.url, retries=8, **FAST)
    second = again.generate(inputs_of(batch)).numpy()
    assert len(server.state.jobs) == jobs  # nothing submitted again
    assert np.array_equal(first, second)
    d = again.diagnostics(batch.clip_ids[0])
    assert d["cached"] == 1 and d["cost"] == 0.0


def test_failed_clips_are_listed_and_the_others_kept(mock, batch):
    server = mock(key=KEY, fail_rate=1.0)
    model = load_model("edit-api", endpoint=server.url, retries=1, cache="off", **FAST)
    with pytest.raises(ClipsFailedError) as err:
        model.generate(inputs_of(batch))
    assert set(err.value.failures) == set(batch.clip_ids)
    assert all("HTTP" in why for why in err.value.failures.values())
    assert KEY not in str(err.value)


def test_wrong_key_is_refused_without_echoing_it(mock, batch, monkeypatch):
    server = mock(key="the-right-one")
    model = load_model("edit-api", endpoint=server.url, retries=0, cache="off", **FAST)
    with pytest.raises(ClipsFailedError) as err:
        model.generate(inputs_of(batch))
    assert "HTTP 401" in str(err.value) and KEY not in str(err.value)


def test_key_is_redacted_even_when_a_server_echoes_it():
    http = HttpClient("http://127.0.0.1:9", KEY)
    assert KEY not in http.redact(f"bad token Bearer {KEY}") and "[redacted]" in http.redact(KEY)


def test_redirect_to_another_host_drops_the_key(mock, batch):
    server = mock(key=KEY, redirect_host="localhost")
    model = load_model("edit-api", endpoint=server.url, cache="off", **FAST)
    model.generate(inputs_of(batch))
    files = [e for e in server.state.log if e["path"].startswith("/files/")]
    results = [e for e in server.state.log if e["path"].startswith("/results/")]
    assert files and results and all(e["host"].startswith("localhost") for e in files)
    assert not any(e["auth"] for e in files)
    assert all(e["auth"] for e in results)  # same origin as the endpoint: key sent


def test_malformed_results_are_conformed_or_refused(mock, batch):
    """Every result is malformed: a wrong-size video is conformed (and marked), bytes that are no video refused."""
    server = mock(malformed_rate=1.0, seed=0)
    model = load_model("edit-api", endpoint=server.url, cache="off", concurrency=1, retries=0, **FAST)
    outcomes = set()
    for _ in range(3):
        try:
            out = model.generate(inputs_of(batch))
            assert tuple(out.shape) == (2, 41, 224, 416, 3)
            assert all(model.diagnostics(c)["conformed"] == 1 for c in batch.clip_ids)
            outcomes.add("conformed")
        except ClipsFailedError as err:
            assert all("returned video refused" in w for w in err.failures.values()), err.failures
            assert all(model.diagnostics(c)["conformed"] == 1 for c in err.done)
            outcomes.add("refused")
            if err.done:
                outcomes.add("conformed")
    assert outcomes == {"conformed", "refused"}
    strict = load_model("edit-api", endpoint=server.url, cache="off", conform=False, retries=0, **FAST)
    with pytest.raises(ClipsFailedError, match="returned video refused"):
        strict.generate(inputs_of(batch))


def test_responses_over_max_bytes_are_refused(mock, batch):
    server = mock()
    model = load_model("edit-api", endpoint=server.url, cache="off", max_bytes=2000, **FAST)
    with pytest.raises(ClipsFailedError, match="over the limit of 2000 bytes"):
        model.generate(inputs_of(batch))


def test_task_style_profile_maps_onto_the_protocol(mock, batch):
    server = mock(profile="task-style")
    model = load_model("edit-api", endpoint=server.url, profile="task-style", cache="off", **FAST)
    assert model.generate(inputs_of(batch)).shape[0] == 2
    assert any(e["path"].startswith("/v1/tasks/") for e in server.state.log)
    p = PROFILES["task-style"]
    with pytest.raises(EditAPIError, match="none of"):
        p.status({"data": {"state": "WEIRD"}})
    with pytest.raises(EditAPIError, match="could leave"):
        p.job_id({"data": {"task_id": "../../etc"}})


def test_mock_cli_serves_on_loopback_and_stops(tmp_path):
    import subprocess
    import sys
    import urllib.error
    import urllib.request

    proc = subprocess.Popen([sys.executable, "-m", "h2r_bench.cli", "edit-api", "mock", "--port", "0", "--seed", "1"],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env={**os.environ, "H2R_EDIT_API_KEY": ""})
    try:
        line = proc.stdout.readline()  # "edit-api mock on http://127.0.0.1:PORT (...)"
        assert "http://127.0.0.1:" in line, line
        url = line.split(" on ")[1].split(" ")[0]
        with pytest.raises(urllib.error.HTTPError) as err:
            urllib.request.urlopen(f"{url}/jobs/job-99999", timeout=10)
        assert err.value.code == 404 and "no job" in json.loads(err.value.read())["error"]
    finally:
        proc.terminate()
        proc.wait(timeout=20)


def test_diagnostics_are_checked_and_summed(tmp_path):
    from h2r_bench.diagnostics import merge_diagnostics, write_clip_diagnostics

    write_clip_diagnostics(tmp_path, "a", {"cost": 0.5, "latency_s": 2.0, "note": "conformed"})
    write_clip_diagnostics(tmp_path, "b", {"cost": 1.5})
    write_clip_diagnostics(tmp_path, "c", {})  # nothing to write
    with pytest.raises(ValueError, match="not finite"):
        write_clip_diagnostics(tmp_path, "d", {"cost": float("nan")})
    with pytest.raises(ValueError, match="not allowed"):
        write_clip_diagnostics(tmp_path, "../x", {"cost": 1.0})
    result = {"per_clip": [{"clip_id": "a"}, {"clip_id": "b"}, {"clip_id": "c"}]}
    merge_diagnostics(result, tmp_path)
    assert result["per_clip"][0]["diagnostics"]["note"] == "conformed" and "diagnostics" not in result["per_clip"][2]
    assert result["diagnostics"]["cost"] == {"sum": 2.0, "mean": 1.0, "n": 2}


def test_timeouts_are_retried_with_backoff_then_reported():
    import socket

    silent = socket.socket()  # accepts connections (kernel backlog) and never answers
    silent.bind(("127.0.0.1", 0))
    silent.listen(8)
    delays = []
    try:
        http = HttpClient(f"http://127.0.0.1:{silent.getsockname()[1]}", KEY, timeout=0.2, retries=2, backoff=0.5,
                          sleep=delays.append)
        with pytest.raises(EditAPIError, match="after 3 attempts") as err:
            http.request("GET", http.endpoint + "/jobs/x")
    finally:
        silent.close()
    assert delays == [0.5, 1.0] and KEY not in str(err.value)
