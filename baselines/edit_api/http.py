"""Bounded, redirect-safe HTTP for the edit-api client (standard library only).

* The API key goes in ``Authorization: Bearer`` only to the endpoint's own origin (scheme, host,
  port); a redirect elsewhere (a CDN holding the result) is followed without it.
* ``timeout`` is a total deadline per attempt (connect, send, headers and body together), not per
  socket read: a server that trickles a byte a second is cut off at the deadline.
* Every body is read up to ``max_bytes``; a larger one is refused before it is held in memory.
* 429, 5xx, timeouts and dropped connections are retried with exponential backoff (honouring a
  short ``Retry-After``); other statuses are returned to the caller. A POST is retried only with
  the caller's ``Idempotency-Key`` header, so a retry never orders a second paid job.
* Every message this module builds passes through :func:`redact`, so the key, a URL's userinfo and
  its query never reach an error, a log line or a file, even when a server echoes them back.
"""

from __future__ import annotations

import contextlib
import http.client
import logging
import socket
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from urllib.parse import urljoin, urlsplit

from h2r_bench.errors import EditAPIError

log = logging.getLogger(__name__)

RETRY_STATUSES = frozenset({429, *range(500, 600)})
REDIRECT_STATUSES = frozenset({301, 302, 303, 307, 308})
MAX_RETRY_AFTER_S = 60.0
_CHUNK = 1 << 16


def origin(url: str) -> tuple[str, str, int]:
    """``(scheme, host, port)`` of a URL, the unit the key is scoped to."""
    parts = urlsplit(url)
    if parts.scheme not in ("http", "https") or not parts.hostname:
        raise EditAPIError(f"{redact_url(url)}: only http(s) URLs with a host are allowed")
    return parts.scheme, parts.hostname.lower(), parts.port or (443 if parts.scheme == "https" else 80)


def redact_url(url: str) -> str:
    """The URL without userinfo and query string (``user:token@`` and presigned ``?token=`` carry credentials)."""
    from h2r_bench.text import redact_urls

    return redact_urls(url)


@dataclass
class Response:
    status: int
    headers: dict[str, str]
    body: bytes
    url: str
    attempts: int = 1


@dataclass
class HttpClient:
    """Requests against one endpoint; ``key`` is sent only to that endpoint's origin."""

    endpoint: str
    key: str | None = None
    timeout: float = 60.0
    max_bytes: int = 256 << 20
    retries: int = 4
    backoff: float = 1.0
    max_redirects: int = 3
    sleep: Callable[[float], None] = time.sleep
    _origin: tuple[str, str, int] = field(init=False)

    def __post_init__(self):
        self._origin = origin(self.endpoint)

    def redact(self, text: object, limit: int = 300) -> str:
        """``text`` with the key and URL credentials replaced, control characters escaped, cut to ``limit``."""
        from h2r_bench.text import printable, redact_urls

        text = str(text)
        if self.key:
            text = text.replace(self.key, "[redacted]")
        return printable(redact_urls(text), limit)

    def request(self, method: str, url: str, body: bytes | None = None, headers: dict[str, str] | None = None,
                max_bytes: int | None = None) -> Response:
        """One request with retries and redirects; the final response whatever its status (after retries)."""
        attempt = 0
        retries = self.retries if method != "POST" or "Idempotency-Key" in (headers or {}) else 0
        while True:
            attempt += 1
            try:
                response = self._follow(method, url, body, headers or {}, max_bytes or self.max_bytes)
            except (TimeoutError, socket.timeout, ConnectionError, http.client.HTTPException, OSError) as err:
                if isinstance(err, EditAPIError):
                    raise
                if attempt > retries:
                    raise EditAPIError(self.redact(f"{method} {redact_url(url)}: {type(err).__name__}: {err} "
                                                   f"(after {attempt} attempts)")) from None
                delay = self.backoff * 2 ** (attempt - 1)
                log.debug("%s %s: %s; retrying in %.1f s", method, redact_url(url), type(err).__name__, delay)
                self.sleep(delay)
                continue
            if response.status in RETRY_STATUSES and attempt <= retries:
                delay = self._retry_delay(response, attempt)
                log.debug("%s %s: HTTP %d; retrying in %.1f s", method, redact_url(url), response.status, delay)
                self.sleep(delay)
                continue
            response.attempts = attempt
            return response

    def _retry_delay(self, response: Response, attempt: int) -> float:
        delay = self.backoff * 2 ** (attempt - 1)
        after = response.headers.get("retry-after", "")
        try:
            delay = max(delay, min(float(after), MAX_RETRY_AFTER_S))
        except ValueError:
            pass
        return delay

    def _follow(self, method: str, url: str, body: bytes | None, headers: dict[str, str], max_bytes: int) -> Response:
        for _ in range(self.max_redirects + 1):
            response = self._once(method, url, body, headers, max_bytes)
            if response.status not in REDIRECT_STATUSES:
                return response
            location = response.headers.get("location")
            if not location:
                raise EditAPIError(f"{method} {redact_url(url)}: HTTP {response.status} without a Location")
            url = urljoin(url, location)
            origin(url)  # http(s) only
            if response.status == 303 or (response.status in (301, 302) and method == "POST"):
                method, body = "GET", None
        raise EditAPIError(f"{method} {redact_url(url)}: more than {self.max_redirects} redirects")

    def _once(self, method: str, url: str, body: bytes | None, headers: dict[str, str], max_bytes: int) -> Response:
        scheme, host, port = origin(url)
        parts = urlsplit(url)
        conn_cls = http.client.HTTPSConnection if scheme == "https" else http.client.HTTPConnection
        conn = conn_cls(host, port, timeout=self.timeout)
        send = dict(headers)
        if self.key and (scheme, host, port) == self._origin:
            send["Authorization"] = f"Bearer {self.key}"
        expired = threading.Event()

        def cut_off() -> None:  # the deadline: whatever the socket is waiting for, it stops now
            expired.set()
            with contextlib.suppress(OSError, AttributeError):
                conn.sock.shutdown(socket.SHUT_RDWR)

        timer = threading.Timer(self.timeout, cut_off)
        timer.daemon = True
        try:
            path = (parts.path or "/") + (f"?{parts.query}" if parts.query else "")
            conn.connect()
            timer.start()
            conn.request(method, path, body=body, headers=send)
            raw = conn.getresponse()
            got = {k.lower(): v for k, v in raw.getheaders()}
            declared = got.get("content-length")
            if declared and declared.isdigit() and int(declared) > max_bytes:
                raise EditAPIError(f"{method} {redact_url(url)}: response of {int(declared)} bytes is over the "
                                   f"limit of {max_bytes} bytes (model option max_bytes)")
            chunks, size = [], 0
            while chunk := raw.read1(_CHUNK):  # what one recv gives, so the deadline is checked as bytes arrive
                size += len(chunk)
                if size > max_bytes:
                    raise EditAPIError(f"{method} {redact_url(url)}: response is over the limit of {max_bytes} "
                                       "bytes (model option max_bytes)")
                if expired.is_set():
                    break
                chunks.append(chunk)
            if expired.is_set():
                raise TimeoutError(f"no complete answer within the deadline of {self.timeout:g} s (model option timeout)")
            return Response(raw.status, got, b"".join(chunks), url)
        except (OSError, http.client.HTTPException) as err:
            # the socket's own timeout (one wait as long as the whole deadline) can fire before the timer thread
            # runs on a loaded machine: the deadline has passed either way
            if (expired.is_set() or isinstance(err, TimeoutError)) and not isinstance(err, EditAPIError):
                raise TimeoutError(f"no complete answer within the deadline of {self.timeout:g} s "
                                   "(model option timeout)") from None
            raise
        finally:
            timer.cancel()
            conn.close()


def multipart(fields: dict[str, str], files: dict[str, tuple[str, str, bytes]]) -> tuple[bytes, str]:
    """``(body, content_type)`` of a multipart/form-data request; ``files``: name -> (filename, mime, bytes)."""
    import secrets

    boundary = f"h2r-{secrets.token_hex(16)}"
    out = bytearray()
    for name, value in fields.items():
        out += (f"--{boundary}\r\nContent-Disposition: form-data; name=\"{name}\"\r\n\r\n").encode()
        out += value.encode("utf-8") + b"\r\n"
    for name, (filename, mime, data) in files.items():
        out += (f"--{boundary}\r\nContent-Disposition: form-data; name=\"{name}\"; filename=\"{filename}\"\r\n"
                f"Content-Type: {mime}\r\n\r\n").encode()
        out += data + b"\r\n"
    out += f"--{boundary}--\r\n".encode()
    return bytes(out), f"multipart/form-data; boundary={boundary}"
