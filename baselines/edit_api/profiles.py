"""Provider profiles: how one API's job calls map onto the documented edit-api protocol.

The ``default`` profile *is* the protocol::

    POST {endpoint}/jobs           multipart: video (mp4), image (png), prompt, [mask (mp4)]  -> {"id": ...}
    GET  {endpoint}/jobs/{id}      -> {"status": "queued|running|succeeded|failed", "result_url" | "error", ["cost"]}
    GET  result_url                -> the edited mp4

A profile renames the fields, the JSON paths (dotted, e.g. ``data.task_id``) and the status words,
so another job API of the same shape needs only a new :class:`Profile`, not new code.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from typing import Any

from h2r_bench.errors import EditAPIError, ModelError
from h2r_bench.text import printable

STATES = ("queued", "running", "succeeded", "failed")


@dataclass(frozen=True)
class Profile:
    name: str
    submit_path: str = "/jobs"
    status_path: str = "/jobs/{id}"
    video_field: str = "video"
    image_field: str = "image"
    mask_field: str = "mask"
    prompt_field: str = "prompt"
    id_key: str = "id"
    status_key: str = "status"
    result_key: str = "result_url"
    error_key: str = "error"
    cost_key: str = "cost"
    # provider's status word -> one of STATES
    states: dict[str, str] = field(default_factory=lambda: {s: s for s in STATES})

    def job_id(self, answer: Any) -> str:
        value = lookup(answer, self.id_key)
        if not isinstance(value, (str, int)) or isinstance(value, bool) or not str(value):
            raise EditAPIError(f"submit answer has no usable job id at {self.id_key!r}")
        return check_job_id(str(value))

    def status(self, answer: Any) -> tuple[str, str | None, str | None, float | None]:
        """``(state, result_url, error, cost)`` of a status answer; ``error`` made safe to print."""
        word = lookup(answer, self.status_key)
        state = self.states.get(word) if isinstance(word, str) else None
        if state is None:
            raise EditAPIError(f"status answer: {self.status_key} = {printable(repr(word), 40)} is none of "
                               f"{', '.join(self.states)}")
        result = lookup(answer, self.result_key)
        error = lookup(answer, self.error_key)
        cost = lookup(answer, self.cost_key)
        if cost is not None and (not isinstance(cost, (int, float)) or isinstance(cost, bool)
                                 or not math.isfinite(cost) or cost < 0):
            raise EditAPIError(f"status answer: {self.cost_key} = {printable(repr(cost), 40)} is not a finite number "
                               ">= 0; the provider's bill is not believable, so the clip is not accepted")
        if state == "succeeded" and not isinstance(result, str):
            raise EditAPIError(f"status answer says succeeded but has no {self.result_key}")
        return (state, result if isinstance(result, str) else None, None if error is None else printable(error, 300),
                None if cost is None else float(cost))


_JOB_ID = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._:-]{0,199}$")


def check_job_id(value: str) -> str:
    """A job id goes into a URL path: letters, digits and ``. _ : -`` only (no ``/``, ``%``-escapes, ``..``)."""
    if not isinstance(value, str) or not _JOB_ID.match(value) or ".." in value:
        raise EditAPIError(f"job id {printable(repr(value), 60)}: only letters, digits and . _ : - are allowed in a "
                           "job id (anything else could leave the status path)")
    return value


def lookup(obj: Any, path: str) -> Any:
    """``obj["a"]["b"]`` for ``"a.b"``; None where a step is missing."""
    for step in path.split("."):
        if not isinstance(obj, dict):
            return None
        obj = obj.get(step)
    return obj


PROFILES: dict[str, Profile] = {
    "default": Profile("default"),
    # An example of mapping a task-style API (``{"data": {"task_id"}}``, upper-case states, nested output)
    # onto the protocol; the mock speaks it with ``--profile task-style``.
    "task-style": Profile(
        "task-style", submit_path="/v1/tasks", status_path="/v1/tasks/{id}", video_field="input_video",
        image_field="reference_image", mask_field="mask_video", id_key="data.task_id", status_key="data.state",
        result_key="data.output.video_url", error_key="data.message", cost_key="data.credits",
        states={"PENDING": "queued", "PROCESSING": "running", "SUCCESS": "succeeded", "FAILURE": "failed"},
    ),
}


def get_profile(name: str) -> Profile:
    if name not in PROFILES:
        raise ModelError(f"edit-api: unknown profile {name!r}; known: {', '.join(PROFILES)}")
    return PROFILES[name]
