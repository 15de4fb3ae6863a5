"""edit-api against hostile and slow servers on loopback (issue 23): every request bounded, no job paid twice,
no number or text from a server believed or printed raw, no credential written."""

from __future__ import annotations

import json
import socket
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

import numpy as np
import pytest

from h2r_bench.baselines.edit_api.http import HttpClient
from h2r_bench.baselines.edit_api.mock import MockConfig, MockServer
from h2r_bench.dataset.loader import PairedClipLoader
from h2r_bench.errors import ClipsFailedError, EditAPIError
from h2r_bench.models import ModelInput, load_model

TINY = Path(__file__).parents[2] / "h2r_bench" / "data" / "sim-h2r" / "tiny"
FAST = {"poll_interval": 0.02, "backoff": 0.0, "timeout": 20, "job_timeout": 60}


@pytest.fixture(autouse=True)
def isolated_cache(monkeypatch, tmp_path):
    monkeypatch.delenv("H2R_EDIT_API_KEY", raising=False)
    monkeypatch.setenv("H2R_BENCH_CACHE", str(tmp_path / "cache"))


@pytest.fixture(scope="module")
def batch():
    return next(iter(PairedClipLoader(TINY, batch_size=2)))


def inputs(batch) -> ModelInput:
    return ModelInput.from_batch(batch, "hi2r", [0] * len(batch))


@pytest.fixture
def mock():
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


@pytest.fixture
def hostile():
    """hostile(handler_method) serves one handler on loopback; the handler gets the BaseHTTPRequestHandler."""
    servers = []

    def start(do_get=None, do_post=None) -> str:
        class Handler(BaseHTTPRequestHandler):
            protocol_version = "HTTP/1.1"

            def log_message(self, *args):
                pass

            def do_GET(self):
                do_get(self)

            def do_POST(self):
                self.rfile.read(int(self.headers.get("Content-Length") or 0))
                do_post(self)

        server = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        server.daemon_threads = True
        threading.Thread(target=server.serve_forever, daemon=True).start()
        servers.append(server)
        return f"http://127.0.0.1:{server.server_address[1]}"

    yield start
    for server in servers:
        server.shutdown()
        server.server_close()


def send_json(handler, obj, status=200, raw: bytes | None = None):
    body = raw if raw is not None else json.dumps(obj).encode()
    handler.send_response(status)
    handler.send_header("Content-Type", "application/json")
    handler.send_header("Content-Length", str(len(body)))
    handler.end_headers()
    handler.wfile.write(body)


def test_a_trickling_server_is_cut_off_at_the_total_deadline(hostile):
    def trickle(h):  # headers at once, then the body one byte every 0.2 s (100 bytes: 20 s)
        h.send_response(200)
        h.send_header("Content-Length", "100")
        h.end_headers()
        try:
            for _ in range(100):
                h.wfile.write(b"x")
                h.wfile.flush()
                time.sleep(0.2)
        except OSError:
            pass

    url = hostile(do_get=trickle)
    http = HttpClient(url, timeout=1.0, retries=1, sleep=lambda s: None)
    start = time.monotonic()
    with pytest.raises(EditAPIError, match="deadline of 1 s"):
        http.request("GET", url + "/jobs/x")
    assert time.monotonic() - start < 4.0  # two attempts of 1 s, not 20 s each


def test_slow_headers_are_cut_off_too(hostile):
    def slow_headers(h):
        try:
            h.wfile.write(b"HTTP/1.1 200 OK\r\n")
            for _ in range(50):
                h.wfile.write(b"X-Slow: 1\r\n")
                h.wfile.flush()
                time.sleep(0.2)
        except OSError:
            pass

    url = hostile(do_get=slow_headers)
    start = time.monotonic()
    with pytest.raises(EditAPIError, match="deadline"):
        HttpClient(url, timeout=1.0, retries=0).request("GET", url + "/x")
    assert time.monotonic() - start < 3.0


def test_a_timed_out_submission_is_retried_under_one_idempotency_key(mock, batch):
    server = mock(submit_delay=1.5)  # the job exists, the answer comes after the client's deadline
    model = load_model("edit-api", endpoint=server.url, cache="off", **{**FAST, "timeout": 0.5, "retries": 3})
    with pytest.raises(ClipsFailedError, match="deadline"):
        model.generate(inputs(batch))
    assert len(server.state.jobs) == 2  # was 8 for 2 clips: each retry ordered a new paid job
    server.state.config.submit_delay = 0.0
    model.generate(inputs(batch))  # the rerun gets the jobs it ordered
    assert len(server.state.jobs) == 2


def test_resume_after_job_timeout_polls_the_jobs_it_has(mock, batch):
    server = mock(latency=3.0)  # jobs stay queued/running for 3 s
    first = load_model("edit-api", endpoint=server.url, cache="off", **{**FAST, "job_timeout": 0.3})
    with pytest.raises(ClipsFailedError, match="job_timeout"):
        first.generate(inputs(batch))
    assert len(server.state.jobs) == 2
    again = load_model("edit-api", endpoint=server.url, cache="off", **FAST)
    out = again.generate(inputs(batch))
    assert tuple(out.shape) == (2, 41, 224, 416, 3)
    assert len(server.state.jobs) == 2  # polled, not ordered again


@pytest.mark.parametrize("price, shown", [(float("nan"), "NaN"), (float("inf"), "Infinity"), (-2e6, "-2000000")])
def test_an_unbelievable_cost_is_one_clear_line(mock, batch, price, shown):
    server = mock(price=price)
    model = load_model("edit-api", endpoint=server.url, cache="off", retries=0, **FAST)
    with pytest.raises(ClipsFailedError) as err:
        model.generate(inputs(batch))
    for why in err.value.failures.values():
        assert shown in why and ("finite number" in why or "not a JSON number" in why), why
        assert "\n" not in why and "Traceback" not in why
    assert len(server.state.jobs) == 2


def test_server_text_is_escaped_and_odd_job_ids_refused(hostile, batch):
    def failed(h):
        send_json(h, {"status": "failed", "error": "\x1b[2J\x1b[31mpwned\u202e"})

    def submit(h):
        send_json(h, {"id": "job-1"})

    url = hostile(do_get=failed, do_post=submit)
    model = load_model("edit-api", endpoint=url, cache="off", retries=0, **FAST)
    with pytest.raises(ClipsFailedError) as err:
        model.generate(inputs(batch))
    text = str(err.value)
    assert "\x1b" not in text and "\u202e" not in text and "\\x1b[2J" in text

    for bad in ("%2e%2e%2fadmin", "..", "a/b", "x?y", "", "a" * 201):
        url = hostile(do_post=lambda h, bad=bad: send_json(h, {"id": bad}), do_get=failed)
        model = load_model("edit-api", endpoint=url, cache="off", retries=0, **FAST)
        with pytest.raises(ClipsFailedError, match="job id|no usable job id"):
            model.generate(inputs(batch))


def test_credentials_in_the_endpoint_reach_no_file_and_no_message(tmp_path, capsys):
    from h2r_bench.cli.main import main

    closed = socket.socket()
    closed.bind(("127.0.0.1", 0))
    port = closed.getsockname()[1]
    closed.close()  # nothing listens there: every clip fails fast
    endpoint = f"http://apikey:USERINFO-SECRET@127.0.0.1:{port}/?token=QUERY-SECRET"
    out = tmp_path / "run"
    assert main(["run", "--model", "edit-api", "--mode", "hi2r", "--out", str(out), "--no-progress",
                 "--model-arg", f"endpoint={endpoint}", "--model-arg", "retries=0", "--model-arg", "cache=off"]) == 2
    captured = capsys.readouterr()
    assert "USERINFO-SECRET" not in captured.err + captured.out and "QUERY-SECRET" not in captured.err + captured.out
    files = [p for p in out.rglob("*") if p.is_file()]
    assert any(p.name == "run.json" for p in files) and any(p.name == ".h2r-bench.lock" for p in files)
    for path in files:
        data = path.read_bytes()
        assert b"USERINFO-SECRET" not in data and b"QUERY-SECRET" not in data, path


def test_a_damaged_cache_entry_is_a_miss(mock, batch, tmp_path):
    from h2r_bench.baselines.edit_api.cache import JobCache
    from h2r_bench.video import write_video

    server = mock()
    model = load_model("edit-api", endpoint=server.url, cache=str(tmp_path / "jobs"), **FAST)
    first = model.generate(inputs(batch)).numpy()
    cache = JobCache(tmp_path / "jobs")
    entries = sorted((tmp_path / "jobs").glob("*/*.mp4"))
    assert len(entries) == 2
    write_video(entries[0], np.zeros((5, 224, 416, 3), np.uint8), fps=8)  # a 5-frame clip where 41 belong
    entries[1].with_suffix(".json").write_text('{"cost": NaN}')
    again = load_model("edit-api", endpoint=server.url, cache=str(tmp_path / "jobs"), **FAST)
    second = again.generate(inputs(batch)).numpy()
    posts = [e for e in server.state.log if e["method"] == "POST"]
    assert second.shape == first.shape and len(posts) == 4  # both were misses: submitted again (the mock
    assert len(server.state.jobs) == 2  # honours the idempotency key, so nothing is ordered twice)
    assert all(cache.get(p.stem) is not None for p in entries)  # and overwrote the damaged entries
