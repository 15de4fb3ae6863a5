"""A loopback server speaking the edit-api protocol, with a deterministic edit and seeded faults.

The edit: the reference image pasted through the mask onto every human frame (without a mask, the
reference blended half and half over the human video). Jobs are ``queued`` for the first half of
``latency`` seconds, ``running`` for the second, then ``succeeded``. Faults, drawn from one seeded
generator in request order: ``fail_rate`` answers 503 or 429 instead; ``malformed_rate`` returns, as
the result, either bytes that are no video or a video of the wrong size and length; ``submit_delay``
answers a submission late (the job already exists). A repeated ``Idempotency-Key`` gets the job it
ordered before, not a new one.

When ``$H2R_EDIT_API_KEY`` is set for the server, job calls without that bearer token get 401;
results are served without one (like presigned URLs). ``redirect_host`` makes result URLs redirect
to the same server under another host name (e.g. ``localhost``), to check the key does not follow.
"""

from __future__ import annotations

import json
import logging
import random
import tempfile
import threading
import time
from dataclasses import dataclass, field
from email.parser import BytesParser
from email.policy import HTTP
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from typing import Any

import numpy as np

from h2r_bench.baselines.edit_api.profiles import Profile, get_profile

log = logging.getLogger(__name__)
MAX_UPLOAD = 64 << 20
HOST = "127.0.0.1"


@dataclass
class MockConfig:
    fail_rate: float = 0.0
    malformed_rate: float = 0.0
    latency: float = 0.0
    seed: int = 0
    profile: str = "default"
    key: str | None = None
    redirect_host: str | None = None
    price: float = 0.05  # cost reported per job
    submit_delay: float = 0.0  # seconds the answer to POST /jobs waits after the job exists (a slow gateway)


@dataclass
class MockState:
    config: MockConfig
    rng: random.Random = field(init=False)
    jobs: dict[str, dict[str, Any]] = field(default_factory=dict)
    by_key: dict[str, str] = field(default_factory=dict)  # Idempotency-Key -> job id
    log: list[dict[str, Any]] = field(default_factory=list)  # method, path, host, auth (bool) of every request
    lock: threading.Lock = field(default_factory=threading.Lock)

    def __post_init__(self):
        self.rng = random.Random(self.config.seed)

    def draw(self, rate: float) -> bool:
        with self.lock:
            return self.rng.random() < rate


def _nest(path: str, value: Any, into: dict) -> dict:
    node = into
    steps = path.split(".")
    for step in steps[:-1]:
        node = node.setdefault(step, {})
    node[steps[-1]] = value
    return into


def _read_video(data: bytes) -> np.ndarray:
    from h2r_bench.video import read_video

    with tempfile.TemporaryDirectory(prefix="h2r-mock-") as tmp:
        path = Path(tmp) / "in.mp4"
        path.write_bytes(data)
        return read_video(path)[0]


def deterministic_edit(human: np.ndarray, reference: np.ndarray, mask: np.ndarray | None) -> np.ndarray:
    """The mock's edit: ``reference`` pasted through ``mask`` (T, H, W) onto each frame of ``human``."""
    if reference.shape != human.shape[1:]:
        from h2r_bench.protocol import resize_cover_crop

        reference = resize_cover_crop(reference, human.shape[2], human.shape[1])
    if mask is None:
        return ((human.astype(np.uint16) + reference[None]) // 2).astype(np.uint8)
    return np.where(mask[..., None], reference[None], human).astype(np.uint8)


def _edit_job(fields: dict[str, bytes], profile: Profile) -> bytes:
    from PIL import Image
    import io

    from h2r_bench.baselines.edit_api.media import video_bytes

    human = _read_video(fields[profile.video_field])
    reference = np.asarray(Image.open(io.BytesIO(fields[profile.image_field])).convert("RGB"))
    mask = None
    if profile.mask_field in fields:
        mask = _read_video(fields[profile.mask_field])[..., 0] > 127
        if mask.shape != human.shape[:3]:
            raise ValueError(f"mask {mask.shape} does not match the video {human.shape[:3]}")
    return video_bytes(deterministic_edit(human, reference, mask))


def _malformed(state: MockState, good: bytes) -> bytes:
    from h2r_bench.baselines.edit_api.media import video_bytes

    if state.draw(0.5):
        return b"this is not an mp4 " * 64
    small = np.zeros((21, 112, 208, 3), np.uint8)  # 21 frames of 208x112: wrong size and length
    small[:, :, ::2] = 200
    return video_bytes(small, fps=4)


class Handler(BaseHTTPRequestHandler):
    server: MockServer
    protocol_version = "HTTP/1.1"

    def log_message(self, fmt, *args):  # quiet: tests run many requests
        log.debug("mock: " + fmt, *args)

    @property
    def state(self) -> MockState:
        return self.server.state

    def _send(self, status: int, body: bytes, content_type: str = "application/json", headers: dict | None = None):
        self.send_response(status)
        self.send_header("Content-Type", content_type)
        self.send_header("Content-Length", str(len(body)))
        for k, v in (headers or {}).items():
            self.send_header(k, v)
        self.end_headers()
        self.wfile.write(body)

    def _json(self, status: int, obj: Any):
        self._send(status, json.dumps(obj).encode())

    def _enter(self, job_call: bool) -> bool:
        """Log the request; answer auth failures and injected faults. True when the call may go on."""
        auth = self.headers.get("Authorization")
        with self.state.lock:
            self.state.log.append({"method": self.command, "path": self.path, "host": self.headers.get("Host"),
                                   "auth": auth is not None})
        key = self.state.config.key
        if job_call and key and auth != f"Bearer {key}":
            self._json(401, {"error": "missing or wrong bearer token"})
            return False
        if self.state.draw(self.state.config.fail_rate):
            if self.state.draw(0.5):
                self._send(429, b'{"error": "rate limited (injected)"}', headers={"Retry-After": "0"})
            else:
                self._json(503, {"error": "unavailable (injected)"})
            return False
        return True

    def do_POST(self):
        profile = get_profile(self.state.config.profile)
        length = int(self.headers.get("Content-Length") or 0)
        if length > MAX_UPLOAD:
            self._json(413, {"error": f"upload over {MAX_UPLOAD} bytes"})
            return
        body = self.rfile.read(length)
        if self.path != profile.submit_path:
            self._json(404, {"error": f"no such route {self.path}"})
            return
        if not self._enter(job_call=True):
            return
        msg = BytesParser(policy=HTTP).parsebytes(
            f"Content-Type: {self.headers.get('Content-Type', '')}\r\n\r\n".encode() + body)
        fields = {}
        for part in msg.iter_parts() if msg.is_multipart() else ():
            name = part.get_param("name", header="content-disposition")
            if name:
                fields[name] = part.get_payload(decode=True) or b""
        missing = [f for f in (profile.video_field, profile.image_field, profile.prompt_field) if f not in fields]
        if missing:
            self._json(400, {"error": f"missing fields {missing}"})
            return
        idempotency = self.headers.get("Idempotency-Key")
        with self.state.lock:
            known = self.state.by_key.get(idempotency) if idempotency else None
        if known is None:
            try:
                result = _edit_job(fields, profile)
            except Exception as err:  # noqa: BLE001 - a bad upload is the client's error, answered as such
                self._json(400, {"error": f"cannot edit: {err}"})
                return
            with self.state.lock:
                known = self.state.by_key.get(idempotency) if idempotency else None
                if known is None:  # one job per key, as a provider that honours Idempotency-Key keeps it
                    known = f"job-{len(self.state.jobs) + 1:05d}"
                    self.state.jobs[known] = {"created": time.monotonic(), "result": result,
                                              "prompt": fields[profile.prompt_field].decode("utf-8", "replace")}
                    if idempotency:
                        self.state.by_key[idempotency] = known
        if self.state.config.submit_delay:
            time.sleep(self.state.config.submit_delay)
        self._json(200, _nest(profile.id_key, known, {}))

    def do_GET(self):
        profile = get_profile(self.state.config.profile)
        status_prefix = profile.status_path.split("{id}")[0]
        if self.path.startswith(status_prefix) and self.path != status_prefix:
            self._status(profile, self.path[len(status_prefix):])
        elif self.path.startswith("/results/") or self.path.startswith("/files/"):
            self._result(self.path.rsplit("/", 1)[-1].removesuffix(".mp4"), redirected=self.path.startswith("/files/"))
        else:
            self._enter(job_call=False)
            self._json(404, {"error": f"no such route {self.path}"})

    def _status(self, profile: Profile, job_id: str):
        if not self._enter(job_call=True):
            return
        job = self.state.jobs.get(job_id)
        if job is None:
            self._json(404, {"error": f"no job {job_id}"})
            return
        elapsed = time.monotonic() - job["created"]
        latency = self.state.config.latency
        state = "queued" if elapsed < latency / 2 else "running" if elapsed < latency else "succeeded"
        word = {v: k for k, v in profile.states.items()}[state]
        answer = _nest(profile.status_key, word, {})
        if state == "succeeded":
            _nest(profile.result_key, f"/results/{job_id}.mp4", answer)
            _nest(profile.cost_key, self.state.config.price, answer)
        self._json(200, answer)

    def _result(self, job_id: str, redirected: bool):
        if not self._enter(job_call=False):
            return
        job = self.state.jobs.get(job_id)
        if job is None:
            self._json(404, {"error": f"no result {job_id}"})
            return
        host = self.state.config.redirect_host
        if host and not redirected:
            port = self.server.server_address[1]
            self._send(302, b"", headers={"Location": f"http://{host}:{port}/files/{job_id}.mp4"})
            return
        body = job["result"]
        if self.state.draw(self.state.config.malformed_rate):
            body = _malformed(self.state, body)
        self._send(200, body, content_type="video/mp4")


class MockServer(ThreadingHTTPServer):
    """``MockServer(MockConfig(...), port=0)``; ``.url`` once bound; ``serve_forever`` / ``shutdown``."""

    daemon_threads = True

    def __init__(self, config: MockConfig | None = None, port: int = 0):
        self.state = MockState(config or MockConfig())
        get_profile(self.state.config.profile)
        super().__init__((HOST, port), Handler)

    @property
    def url(self) -> str:
        return f"http://{HOST}:{self.server_address[1]}"

    def start(self) -> threading.Thread:
        """Serve from a daemon thread (tests); stop with ``shutdown()`` then ``server_close()``."""
        thread = threading.Thread(target=self.serve_forever, name="edit-api-mock", daemon=True)
        thread.start()
        return thread
