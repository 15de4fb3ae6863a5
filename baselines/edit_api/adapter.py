"""``edit-api`` / ``edit-api-masked``: a general-purpose video editor behind a job API as a baseline.

The Mitty paper's second group of baselines (Kling, MoCha, Aleph) edit the human video given one
robot reference image (the first robot frame, so ``hi2r`` only), a prompt and, for some, a mask of
the arm region. This adapter submits each clip as a job (``client``), caches the answer by content
(``cache``), checks the returned video against the protocol (``media``) and reports latency and cost
per clip through :meth:`VideoModel.diagnostics`.

Masks (``mask=``): ``none``; ``robot``: the sim splits' robot-region mask, a privileged label, so it
is served by the separate name ``edit-api-masked`` (marked privileged); ``hand``: the hand mask of
the synthesis pipeline's segmentation stage (``h2r_bench.baselines.masquerade.segment.hand_masks``),
used when that module exists.

The API key comes only from ``$H2R_EDIT_API_KEY``; it is never an option, so it never reaches
run.json or metrics.json, and it is sent only to the endpoint's own host.
"""

from __future__ import annotations

import logging
import os
import time
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numpy as np
import torch

from h2r_bench.baselines.edit_api.cache import JobCache, JobLedger, content_key
from h2r_bench.baselines.edit_api.client import JobClient
from h2r_bench.baselines.edit_api.http import HttpClient, origin, redact_url
from h2r_bench.baselines.edit_api.media import decode_result, mask_bytes, png_bytes, video_bytes
from h2r_bench.baselines.edit_api.profiles import PROFILES, get_profile
from h2r_bench.errors import ClipsFailedError, EditAPIError, EditAPIJobFailed, ModelError
from h2r_bench.models.base import ModelInput, VideoModel
from h2r_bench.models.options import Option
from h2r_bench.protocol import PROTOCOL

log = logging.getLogger(__name__)

KEY_ENV = "H2R_EDIT_API_KEY"
DEFAULT_ENDPOINT = "http://127.0.0.1:8765"  # `h2r-bench edit-api mock`'s default port
DEFAULT_PROMPT = ("Replace the human arm and hand with the robot arm shown in the reference image, "
                  "doing exactly the same motion: {task}")
MASKS = ("none", "robot", "hand")
HAND_MASK_HOOK = "h2r_bench.baselines.masquerade.segment:hand_masks"

DEFAULTS: dict[str, Any] = {
    "endpoint": DEFAULT_ENDPOINT, "profile": "default", "prompt": DEFAULT_PROMPT, "mask": "none",
    "concurrency": 4, "timeout": 60.0, "job_timeout": 1800.0, "poll_interval": 2.0, "retries": 4,
    "backoff": 1.0, "max_bytes": 256 << 20, "cache": None, "conform": True,
}


def hand_masks(video: np.ndarray) -> np.ndarray:
    """(T, H, W) bool hand masks from the synthesis pipeline's segmentation stage (Masquerade's segment stage)."""
    import importlib

    module, _, attr = HAND_MASK_HOOK.partition(":")
    try:
        fn = getattr(importlib.import_module(module), attr)
    except (ImportError, AttributeError) as err:
        raise ModelError(f"edit-api: mask=hand needs {HAND_MASK_HOOK} (the segmentation stage of "
                         f"baselines/masquerade), which is not available ({err}); use mask=none") from None
    return np.asarray(fn(video), dtype=bool)


class EditAPI(VideoModel):
    name = "edit-api"
    description = "video-editing API job (human video + first robot frame + prompt [+ hand mask]); hi2r only"
    modes = frozenset({"hi2r"})
    default_mask = "none"
    options = {
        "endpoint": Option(f"base URL of the job API (default {DEFAULT_ENDPOINT}, the mock's)"),
        "profile": Option("provider profile mapping its API onto the protocol (default default)",
                          choices=tuple(PROFILES)),
        "prompt": Option("prompt template; {task} is replaced by the clip's task text"),
        "mask": Option("none or hand (edit-api); robot (edit-api-masked: the sim splits' privileged robot mask)",
                       choices=MASKS),
        "concurrency": Option("jobs in flight at once within a batch (default 4; use --batch-size to feed it)", int,
                              minimum=1, changes_output=False),
        "timeout": Option("seconds per HTTP request attempt, in all: connect, headers and body (default 60)", float,
                          minimum=0, changes_output=False),
        "job_timeout": Option("seconds a job may stay queued/running (default 1800)", float, minimum=0,
                              changes_output=False),
        "poll_interval": Option("seconds between status polls (default 2)", float, minimum=0, changes_output=False),
        "retries": Option("retries of a request on 429, 5xx, timeouts (default 4, exponential backoff)", int, minimum=0,
                          changes_output=False),
        "backoff": Option("first backoff delay in seconds, doubled each retry (default 1)", float, minimum=0,
                          changes_output=False),
        "max_bytes": Option("largest response accepted, in bytes (default 256 MiB)", int, minimum=1,
                            changes_output=False),
        "cache": Option("cache folder of finished jobs (default <cache home>/edit-api), or off", changes_output=False),
        "conform": Option("resample a returned video of another length/size to the protocol (default true) or refuse it",
                          bool),
    }

    def __init__(self, device: str = "cpu", **config: Any):
        super().__init__(device=device, **config)
        self.settings = {**DEFAULTS, "mask": self.default_mask, **self.config}  # config: checked against `options`
        s = self.settings
        if s["mask"] == "robot" and not self.uses_privileged:
            raise ModelError(f"{self.name}: mask=robot reads the split's robot mask, a privileged label; "
                             "use --model edit-api-masked (marked privileged in every result)")
        if s["mask"] != "robot" and self.uses_privileged:
            raise ModelError(f"{self.name}: this name is for mask=robot; use --model edit-api for mask={s['mask']}")
        if "{task}" not in str(s["prompt"]):
            raise ModelError(f"{self.name}: prompt must contain {{task}}, got {s['prompt']!r}")
        try:
            origin(str(s["endpoint"]))
        except EditAPIError as err:
            raise ModelError(f"{self.name}: endpoint: {err}") from None
        self.profile = get_profile(s["profile"])
        self._key = os.environ.get(KEY_ENV) or None
        if self._key is None:
            log.warning("%s: $%s is not set; requests go without Authorization", self.name, KEY_ENV)
        from h2r_bench.splits import cache_home

        if s["cache"] in (None, "on"):
            self.cache: JobCache | None = JobCache(cache_home() / "edit-api")
        else:
            self.cache = None if s["cache"] in ("off", False) else JobCache(str(s["cache"]))
        # jobs submitted and not yet fetched, kept even with cache=off: a resumed run never orders a job twice
        self.jobs = JobLedger(self.cache.root if self.cache else cache_home() / "edit-api")
        self._diagnostics: dict[str, dict[str, float | int | str]] = {}

    def info(self) -> dict[str, Any]:
        info = super().info()
        info["api"] = {"endpoint": redact_url(str(self.settings["endpoint"])), "profile": self.profile.name,
                       "mask": self.settings["mask"],
                       "auth": f"bearer token from ${KEY_ENV}" if self._key else "none"}
        return info

    def diagnostics(self, clip_id: str) -> dict[str, float | int | str]:
        return self._diagnostics.pop(clip_id, {})

    def _client(self) -> JobClient:
        s = self.settings
        http = HttpClient(str(s["endpoint"]), self._key, timeout=float(s["timeout"]), max_bytes=int(s["max_bytes"]),
                          retries=int(s["retries"]), backoff=float(s["backoff"]))
        return JobClient(http, self.profile, poll_interval=float(s["poll_interval"]),
                         job_timeout=float(s["job_timeout"]))

    def _mask(self, inputs: ModelInput, i: int, human: np.ndarray) -> np.ndarray | None:
        mode = self.settings["mask"]
        if mode == "robot":
            labels = (inputs.privileged or [{}])[i]
            if "robot_mask" not in labels:
                raise ModelError(f"{self.name}: clip {inputs.clip_ids[i]} has no robot_mask label (only the sim "
                                 "splits have one); use --model edit-api")
            return np.asarray(labels["robot_mask"], dtype=bool)
        if mode == "hand":
            return hand_masks(human)
        return None

    def _one(self, clip_id: str, human: np.ndarray, first: np.ndarray, mask: np.ndarray | None,
             task: str) -> np.ndarray:
        s = self.settings
        prompt = str(s["prompt"]).replace("{task}", task)
        settings = {"endpoint": str(s["endpoint"]).rstrip("/"), "profile": self.profile.name, "prompt": prompt,
                    "mask": s["mask"], "conform": bool(s["conform"])}
        key = content_key(settings, human, first, mask)
        start = time.monotonic()
        hit = self.cache.get(key) if self.cache else None
        if hit is not None:
            frames, record = hit
            self._diagnostics[clip_id] = {"latency_s": round(time.monotonic() - start, 4), "cost": 0.0, "cached": 1,
                                          "requests": 0, "conformed": int(record.get("conformed", 0)),
                                          "original_latency_s": float(record.get("latency_s", 0.0))}
            return frames
        client = self._client()
        job_id, submitted = self.jobs.get(key), 0
        if job_id is None:  # else a job an interrupted run ordered: poll it, do not pay again
            mask_mp4 = mask_bytes(mask) if mask is not None else None
            job_id, submitted = client.submit(video_bytes(human), png_bytes(first), prompt, mask_mp4, idempotency_key=key)
            self.jobs.put(key, job_id)
        try:
            job = client.wait(job_id)
        except EditAPIJobFailed:
            self.jobs.drop(key)  # over: a rerun may order it again
            raise
        frames, conformed = decode_result(job.video, conform=bool(s["conform"]))
        latency = round(time.monotonic() - start, 4)
        record = {"cost": job.cost, "latency_s": latency, "job_id": job.job_id, "conformed": int(conformed)}
        if self.cache:
            self.cache.put(key, frames, record, fps=PROTOCOL.fps)
        self.jobs.drop(key)
        self._diagnostics[clip_id] = {"latency_s": latency, "cost": float(job.cost or 0.0), "cached": 0,
                                      "requests": job.requests + submitted, "conformed": int(conformed)}
        return frames

    def generate(self, inputs: ModelInput) -> torch.Tensor:
        human = inputs.human.cpu().numpy()
        first = inputs.first_robot_frame.cpu().numpy()
        masks = [self._mask(inputs, i, human[i]) for i in range(len(inputs.clip_ids))]
        done: dict[str, np.ndarray] = {}
        failures: dict[str, str] = {}
        with ThreadPoolExecutor(max_workers=min(int(self.settings["concurrency"]), len(inputs.clip_ids))) as pool:
            futures = {cid: pool.submit(self._one, cid, human[i], first[i], masks[i], inputs.task[i])
                       for i, cid in enumerate(inputs.clip_ids)}
            for cid, future in futures.items():
                try:
                    done[cid] = future.result()
                except EditAPIError as err:
                    failures[cid] = str(err)
        if failures:
            raise ClipsFailedError(failures, done=done)
        return torch.from_numpy(np.stack([done[c] for c in inputs.clip_ids]))


class EditAPIMasked(EditAPI):
    name = "edit-api-masked"
    description = "edit-api given the sim splits' robot-region mask (a privileged label); hi2r only"
    uses_privileged = True
    default_mask = "robot"
