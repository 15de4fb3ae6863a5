"""The job protocol: submit (human video, reference image, prompt, optional mask) -> poll -> fetch.

``submit`` sends one ``Idempotency-Key`` (the clip's content key) with every attempt of the POST, so a
retried submission orders one job; ``wait`` polls a job id (a new one, or one the adapter's job ledger
kept from an interrupted run) and fetches the result. Answers holding NaN or Infinity are refused.
"""

from __future__ import annotations

import json
import logging
import time
from collections.abc import Callable
from dataclasses import dataclass
from urllib.parse import urljoin

from h2r_bench.baselines.edit_api.http import HttpClient, Response, multipart, redact_url
from h2r_bench.baselines.edit_api.profiles import Profile, check_job_id
from h2r_bench.errors import EditAPIError, EditAPIJobFailed

log = logging.getLogger(__name__)
MAX_JSON_BYTES = 1 << 20


@dataclass
class JobResult:
    video: bytes
    job_id: str
    cost: float | None
    requests: int  # HTTP attempts in all (retries included)


@dataclass
class JobClient:
    http: HttpClient
    profile: Profile
    poll_interval: float = 2.0
    job_timeout: float = 1800.0
    clock: Callable[[], float] = time.monotonic

    def url(self, path: str) -> str:
        return self.http.endpoint.rstrip("/") + path

    def _json(self, response: Response, what: str) -> object:
        if response.status >= 400:
            raise EditAPIError(self.http.redact(f"{what}: HTTP {response.status} "
                                                f"{response.body[:200].decode('utf-8', 'replace')!r}"))
        try:
            return json.loads(response.body, parse_constant=_refuse_constant)
        except _NonFinite as err:
            raise EditAPIError(f"{what}: the answer holds {err} (not a JSON number)") from None
        except (ValueError, UnicodeDecodeError, RecursionError):
            raise EditAPIError(f"{what}: answer is not JSON ({len(response.body)} bytes)") from None

    def submit(self, video: bytes, image: bytes, prompt: str, mask: bytes | None, idempotency_key: str) -> tuple[str, int]:
        """``POST`` the job once (retried under one ``Idempotency-Key``, so at most one job is ordered); (id, requests)."""
        p = self.profile
        files = {p.video_field: ("human.mp4", "video/mp4", video), p.image_field: ("reference.png", "image/png", image)}
        if mask is not None:
            files[p.mask_field] = ("mask.mp4", "video/mp4", mask)
        body, content_type = multipart({p.prompt_field: prompt}, files)
        r = self.http.request("POST", self.url(p.submit_path), body=body, max_bytes=MAX_JSON_BYTES,
                              headers={"Content-Type": content_type, "Idempotency-Key": idempotency_key})
        return p.job_id(self._json(r, f"POST {p.submit_path}")), r.attempts

    def wait(self, job_id: str) -> JobResult:
        """Poll a submitted job until it ends, then fetch its video (:class:`EditAPIJobFailed` when it failed)."""
        p = self.profile
        status_url = self.url(p.status_path.format(id=check_job_id(job_id)))
        deadline = self.clock() + self.job_timeout
        requests = 0
        while True:
            r = self.http.request("GET", status_url, max_bytes=MAX_JSON_BYTES)
            requests += r.attempts
            state, result_url, error, cost = p.status(self._json(r, f"GET {redact_url(status_url)}"))
            if state == "succeeded":
                break
            if state == "failed":
                raise EditAPIJobFailed(self.http.redact(f"job {job_id} failed: {error or 'no reason given'}"))
            if self.clock() > deadline:
                raise EditAPIError(f"job {job_id} still {state} after {self.job_timeout:g} s "
                                   "(model option job_timeout; --resume polls this job again, it is not ordered twice)")
            self.http.sleep(self.poll_interval)
        result_url = urljoin(status_url, result_url)
        r = self.http.request("GET", result_url)
        requests += r.attempts
        if r.status >= 400:
            raise EditAPIError(self.http.redact(f"job {job_id}: GET {redact_url(result_url)}: HTTP {r.status}"))
        log.debug("job %s: %d bytes, cost %s", job_id, len(r.body), cost)
        return JobResult(r.body, job_id, cost, requests)

    def run(self, video: bytes, image: bytes, prompt: str, mask: bytes | None = None,
            idempotency_key: str | None = None) -> JobResult:
        """Submit, then wait (what a caller without a job ledger does)."""
        import secrets

        job_id, requests = self.submit(video, image, prompt, mask, idempotency_key or secrets.token_hex(16))
        result = self.wait(job_id)
        result.requests += requests
        return result


class _NonFinite(ValueError):
    pass


def _refuse_constant(name: str):
    raise _NonFinite(name)
