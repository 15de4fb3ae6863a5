"""Embodiment consistency: does the generated robot look like the reference robot?

Three components, each on [0, 1], higher = more alike, computed per clip:

* ``clip_similarity``: CLIP image embeddings (``transformers`` ``CLIPVisionModelWithProjection``
  from a local directory, its own ``preprocessor_config.json``) of generated frame ``t`` and
  reference frame ``t``; cosine similarity mapped to [0, 1] as ``(cos + 1) / 2``; mean over frames.
* ``dreamsim_similarity``: ``1 - DreamSim distance`` (the ``dreamsim`` package, weights from a local
  cache directory), clipped to [0, 1]; mean over the same frames.
* ``human_score``: read from a CSV (columns ``clip_id,score``) or JSON (``{clip_id: score}``) file.

Frames: ``num_frames`` (default 8) evenly spaced over the clip, first and last included.
The embodiment score is ``100 x`` the mean of the components used, reported with their names.

Nothing is downloaded. A component whose package or weights are missing is reported unavailable by
:meth:`EmbodimentScorer.status_by_component` (where it looked, how to provide it) and left out of every score;
it is never silently replaced. Optional ``h2r_weights.json`` (``{"label": "..."}``) in a weights
directory names the weights in the output (tests write ``"tiny-random (test)"``); without it the
directory itself is the label.
"""

from __future__ import annotations

import contextlib
import csv
import importlib.util
import json
import math
import os
import sys
from collections.abc import Iterator, Mapping
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch

from h2r_bench.errors import MetricUnavailableError, ScoreFileError, WeightsUnavailableError

CLIP = "clip_similarity"
DREAMSIM = "dreamsim_similarity"
HUMAN = "human_score"
COMPONENTS = (CLIP, DREAMSIM, HUMAN)

WEIGHTS_ROOT_ENV = "H2R_BENCH_WEIGHTS"
WEIGHTS_LABEL_FILE = "h2r_weights.json"
DEFAULT_NUM_FRAMES = 8
DREAMSIM_VERSION = "0.2.1"

# Files dreamsim 0.2.1's own check looks for before it would download (dreamsim.model.download_weights),
# plus the torch.hub cache that its DINO branch loads from (facebookresearch/dino:main).
_DINO_HUB = ["facebookresearch_dino_main/hubconf.py", "checkpoints/dino_vitbase16_pretrain.pth"]
DREAMSIM_REQUIRED = {
    "ensemble": ["dino_vitb16_pretrain.pth", "open_clip_vitb16_pretrain.pth.tar", "clip_vitb16_pretrain.pth.tar",
                 "ensemble_lora/adapter_config.json", *_DINO_HUB],
    "dino_vitb16": ["dino_vitb16_pretrain.pth", "dino_vitb16_single_lora/adapter_config.json", *_DINO_HUB],
    "clip_vitb32": ["clip_vitb32_pretrain.pth.tar", "clip_vitb32_single_lora/adapter_config.json"],
    "open_clip_vitb32": ["open_clip_vitb32_pretrain.pth.tar", "open_clip_vitb32_single_lora/adapter_config.json"],
}


def weights_root() -> Path:
    """``$H2R_BENCH_WEIGHTS``, else ``<cache home>/weights`` (``~/.cache/h2r-bench/weights``)."""
    from h2r_bench.splits import cache_home

    return Path(os.environ.get(WEIGHTS_ROOT_ENV) or cache_home() / "weights").expanduser()


def default_clip_dir() -> Path:
    return weights_root() / "clip"


def default_dreamsim_dir() -> Path:
    return weights_root() / "dreamsim"


@dataclass(frozen=True)
class ComponentStatus:
    """Whether a component can be scored, with the weights it uses or why not and how to fix it."""

    name: str
    available: bool
    weights: str | None = None
    path: str | None = None
    reason: str | None = None
    how_to_fix: str | None = None

    def to_dict(self) -> dict:
        return {k: v for k, v in asdict(self).items() if v is not None and k != "name"}


def sample_frames(num_total: int, num_frames: int | None = DEFAULT_NUM_FRAMES) -> np.ndarray:
    """Indices of ``num_frames`` frames evenly spaced over ``num_total`` (all frames when None or more)."""
    if num_frames is None or num_frames >= num_total:
        return np.arange(num_total)
    return np.unique(np.linspace(0, num_total - 1, num_frames).round().astype(np.int64))


def _weights_label(directory: Path) -> str:
    sidecar = directory / WEIGHTS_LABEL_FILE
    if sidecar.is_file():
        try:
            label = json.loads(sidecar.read_text()).get("label")
        except (OSError, ValueError, AttributeError):
            label = None
        if isinstance(label, str) and label:
            return label
    return str(directory)


def _as_clip(x: torch.Tensor | np.ndarray, name: str) -> np.ndarray:
    arr = x.cpu().numpy() if isinstance(x, torch.Tensor) else np.asarray(x)
    if arr.ndim != 4 or arr.shape[-1] != 3 or arr.dtype != np.uint8:
        raise ValueError(f"{name} must be one uint8 clip (T, H, W, 3), got {arr.shape} {arr.dtype}")
    return arr


@contextlib.contextmanager
def _no_downloads(component: str, directory: Path) -> Iterator[None]:
    """Make torch.hub downloads raise while a third-party model loads; keep its prints off stdout.

    (transformers is held offline by ``local_files_only=True`` at each call instead.)
    """
    import torch.hub

    def refuse(url, dst, *args, **kwargs):
        raise WeightsUnavailableError(
            component, directory, f"it tried to download {url}; place the file in {directory} beforehand"
        )

    original = torch.hub.download_url_to_file
    torch.hub.download_url_to_file = refuse
    try:
        with contextlib.redirect_stdout(sys.stderr):
            yield
    finally:
        torch.hub.download_url_to_file = original


# --------------------------------------------------------------------------------------------------
# Components


class _ClipComponent:
    HOW_TO = (
        "Save a CLIP checkpoint there (on a machine with internet): `hf download openai/clip-vit-base-patch32 "
        "--local-dir DIR` or CLIPModel/CLIPImageProcessor.save_pretrained(DIR); pass it as clip_dir or put it at "
        f"${WEIGHTS_ROOT_ENV}/clip"
    )

    def __init__(self, directory: Path, device: torch.device):
        self.directory, self.device = directory, device
        self.model = self.processor = None

    def check(self) -> ComponentStatus:
        d = self.directory
        missing = [f for f in ("config.json", "preprocessor_config.json") if not (d / f).is_file()]
        weight_files = ("model.safetensors", "model.safetensors.index.json", "pytorch_model.bin")
        if not any((d / f).is_file() for f in weight_files):
            missing.append("model.safetensors (or pytorch_model.bin)")
        if importlib.util.find_spec("transformers") is None:
            return ComponentStatus(CLIP, False, path=str(d), reason="transformers is not installed",
                                   how_to_fix="pip install transformers")
        if missing:
            what = "no such directory" if not d.is_dir() else "missing " + ", ".join(missing)
            return ComponentStatus(CLIP, False, path=str(d), reason=what, how_to_fix=self.HOW_TO)
        return ComponentStatus(CLIP, True, weights=_weights_label(d), path=str(d))

    def _load(self) -> None:
        from transformers import CLIPImageProcessor, CLIPVisionModelWithProjection
        from transformers.utils import logging as hf_logging

        verbosity = hf_logging.get_verbosity()
        hf_logging.set_verbosity_error()  # a full CLIPModel directory has text weights this class ignores
        try:
            with _no_downloads(CLIP, self.directory):
                model, info = CLIPVisionModelWithProjection.from_pretrained(
                    self.directory, local_files_only=True, output_loading_info=True
                )
                processor = CLIPImageProcessor.from_pretrained(self.directory, local_files_only=True)
        finally:
            hf_logging.set_verbosity(verbosity)
        if info.get("missing_keys"):
            raise WeightsUnavailableError(
                CLIP, self.directory,
                f"the checkpoint lacks {sorted(info['missing_keys'])[:5]}: not a CLIP vision model",
            )
        self.model, self.processor = model.eval().requires_grad_(False).to(self.device), processor

    @torch.inference_mode()
    def similarity(self, pred: np.ndarray, ref: np.ndarray) -> float:
        if self.model is None:
            self._load()
        pixels = self.processor(images=list(pred) + list(ref), return_tensors="pt")["pixel_values"]
        embeds = self.model(pixel_values=pixels.to(self.device)).image_embeds.to(torch.float64)
        embeds = torch.nn.functional.normalize(embeds, dim=-1)
        cos = (embeds[: len(pred)] * embeds[len(pred) :]).sum(dim=-1)
        return float(((cos + 1.0) / 2.0).clamp(0.0, 1.0).mean())


class _DreamSimComponent:
    def __init__(self, directory: Path, device: torch.device, dreamsim_type: str):
        if dreamsim_type not in DREAMSIM_REQUIRED:
            raise ValueError(f"dreamsim_type must be one of {sorted(DREAMSIM_REQUIRED)}, got {dreamsim_type!r}")
        self.directory, self.device, self.dreamsim_type = directory, device, dreamsim_type
        self.model = self.preprocess = None

    def how_to(self) -> str:
        return (
            f"pip install dreamsim=={DREAMSIM_VERSION}; then on a machine with internet run "
            f"`python -c \"from dreamsim import dreamsim; dreamsim(pretrained=True, device='cpu', "
            f"cache_dir='DIR', dreamsim_type='{self.dreamsim_type}')\"` and copy DIR (including its torch.hub "
            f"files) to {self.directory} (or pass dreamsim_dir / set ${WEIGHTS_ROOT_ENV})"
        )

    def check(self) -> ComponentStatus:
        d = self.directory
        if "dreamsim" not in sys.modules and importlib.util.find_spec("dreamsim") is None:
            return ComponentStatus(DREAMSIM, False, path=str(d), reason="the dreamsim package is not installed",
                                   how_to_fix=self.how_to())
        missing = [f for f in DREAMSIM_REQUIRED[self.dreamsim_type] if not (d / f).is_file()]
        if missing:
            what = "no such directory" if not d.is_dir() else "missing " + ", ".join(missing)
            return ComponentStatus(DREAMSIM, False, path=str(d), reason=what, how_to_fix=self.how_to())
        return ComponentStatus(DREAMSIM, True, weights=f"{_weights_label(d)} ({self.dreamsim_type})", path=str(d))

    def _load(self) -> None:
        import dreamsim

        with _no_downloads(DREAMSIM, self.directory):
            model, preprocess = dreamsim.dreamsim(
                pretrained=True,
                device=str(self.device),
                cache_dir=str(self.directory),
                dreamsim_type=self.dreamsim_type,
            )
        self.model, self.preprocess = model.eval(), preprocess

    @torch.inference_mode()
    def similarity(self, pred: np.ndarray, ref: np.ndarray) -> float:
        from PIL import Image

        if self.model is None:
            self._load()

        def batch(frames: np.ndarray) -> torch.Tensor:
            return torch.cat([self.preprocess(Image.fromarray(f)) for f in frames]).to(self.device)

        distance = self.model(batch(pred), batch(ref)).reshape(-1).to(torch.float64)
        return float((1.0 - distance).clamp(0.0, 1.0).mean())


def load_human_scores(path: str | Path) -> dict[str, float]:
    """``{clip_id: score}`` from a CSV (header ``clip_id,score``) or JSON object; scores finite in [0, 1]."""
    path = Path(path)
    if not path.is_file():
        raise ScoreFileError(path, "no such file; give a CSV (clip_id,score) or JSON {clip_id: score}")
    pairs: list[tuple[str, object]] = []
    if path.suffix.lower() == ".json":
        try:
            data = json.loads(path.read_text())
        except ValueError as err:
            raise ScoreFileError(path, f"not valid JSON ({err})") from err
        if not isinstance(data, dict):
            raise ScoreFileError(path, f"expected a JSON object {{clip_id: score}}, got {type(data).__name__}")
        pairs = list(data.items())
    elif path.suffix.lower() == ".csv":
        with path.open(newline="") as f:
            reader = csv.DictReader(f)
            if not reader.fieldnames or not {"clip_id", "score"} <= set(reader.fieldnames):
                raise ScoreFileError(path, f"the CSV header must name clip_id and score, got {reader.fieldnames}")
            pairs = [(row["clip_id"], row["score"]) for row in reader]
    else:
        raise ScoreFileError(path, f"unknown suffix {path.suffix!r}: use .csv or .json")
    scores: dict[str, float] = {}
    for clip_id, raw in pairs:
        try:
            value = float(raw)
        except (TypeError, ValueError):
            raise ScoreFileError(path, f"clip {clip_id!r}: score {raw!r} is not a number") from None
        if not (math.isfinite(value) and 0.0 <= value <= 1.0):
            raise ScoreFileError(path, f"clip {clip_id!r}: score {value} is outside [0, 1]")
        if clip_id in scores:
            raise ScoreFileError(path, f"clip {clip_id!r} is scored twice")
        scores[clip_id] = value
    return scores


# --------------------------------------------------------------------------------------------------
# Scorer


class EmbodimentScorer:
    """Per-clip embodiment components from local weights; see the module docstring for the recipe.

    ``clip_dir`` / ``dreamsim_dir`` default to ``$H2R_BENCH_WEIGHTS/{clip,dreamsim}``; ``human_scores``
    is a CSV/JSON file or None (component unavailable). Models load on the first :meth:`score`.
    """

    def __init__(
        self,
        clip_dir: Path | None = None,
        dreamsim_dir: Path | None = None,
        human_scores: Path | Mapping[str, float] | None = None,
        *,
        device: str | torch.device = "cpu",
        num_frames: int | None = DEFAULT_NUM_FRAMES,
        dreamsim_type: str = "ensemble",
    ):
        device = torch.device(device)
        self.num_frames = num_frames
        self._clip = _ClipComponent(Path(clip_dir) if clip_dir else default_clip_dir(), device)
        self._dreamsim = _DreamSimComponent(
            Path(dreamsim_dir) if dreamsim_dir else default_dreamsim_dir(), device, dreamsim_type
        )
        if isinstance(human_scores, Mapping):  # already loaded, e.g. from an expert-study scores file
            self._human_path, self._human = Path("<expert study scores>"), dict(human_scores)
        else:
            self._human_path = Path(human_scores) if human_scores else None
            self._human = load_human_scores(self._human_path) if self._human_path else None
        self._status = {CLIP: self._clip.check(), DREAMSIM: self._dreamsim.check(), HUMAN: self._human_status()}

    def _human_status(self) -> ComponentStatus:
        if self._human_path is None:
            return ComponentStatus(HUMAN, False, reason="no human score file given",
                                   how_to_fix="pass human_scores=FILE (CSV clip_id,score or JSON {clip_id: score})")
        return ComponentStatus(HUMAN, True, weights=f"{len(self._human)} clips rated", path=str(self._human_path))

    group = "embodiment"
    thread = "main"  # its models run in the evaluator's main thread, beside the I3D forward

    @classmethod
    def from_config(cls, split, config) -> EmbodimentScorer:
        return cls(config.clip_weights, config.dreamsim_weights, config.human_scores, device=config.device)

    def status_by_component(self) -> dict[str, dict]:
        """Per component: ``available`` and ``weights``/``path``, or ``reason``, ``path``, ``how_to_fix``."""
        return {name: self._status[name].to_dict() for name in COMPONENTS}

    def status(self) -> str | None:
        """None when some component is available (the evaluator's scorer protocol), else why none is."""
        return None if self.available() else "no embodiment component available"

    @property
    def names(self) -> list[str]:
        return self.available()

    def available(self) -> list[str]:
        return [name for name in COMPONENTS if self._status[name].available]

    def score(self, clip_id: str, pred: torch.Tensor | np.ndarray, ref: torch.Tensor | np.ndarray) -> dict[str, float]:
        """``{component: similarity in [0, 1]}`` for every available component, for one clip."""
        pred, ref = _as_clip(pred, "pred"), _as_clip(ref, "ref")
        if pred.shape != ref.shape:
            raise ValueError(f"pred {pred.shape} and ref {ref.shape} must have the same shape")
        idx = sample_frames(len(pred), self.num_frames)
        out: dict[str, float] = {}
        if self._status[CLIP].available:
            out[CLIP] = self._clip.similarity(pred[idx], ref[idx])
        if self._status[DREAMSIM].available:
            out[DREAMSIM] = self._dreamsim.similarity(pred[idx], ref[idx])
        if self._human is not None:
            if clip_id not in self._human:
                raise ScoreFileError(self._human_path, f"no score for clip {clip_id!r}; add it or drop the file")
            out[HUMAN] = self._human[clip_id]
        return out


@dataclass(frozen=True)
class EmbodimentScore:
    value: float  # 100 x the mean of the components
    components: tuple[str, ...]

    def to_dict(self) -> dict:
        return {"embodiment": self.value, "components": list(self.components)}


def embodiment_score(components: Mapping[str, float]) -> EmbodimentScore:
    """``100 x`` the mean of the component similarities (each in [0, 1]), with the names used."""
    unknown = sorted(set(components) - set(COMPONENTS))
    if unknown:
        raise ValueError(f"unknown embodiment components {unknown}; expected some of {list(COMPONENTS)}")
    if not components:
        raise MetricUnavailableError(
            "embodiment: no component is available (see EmbodimentScorer.status_by_component() for the paths and fixes)"
        )
    for name, value in components.items():
        if not (math.isfinite(value) and 0.0 <= value <= 1.0):
            raise ValueError(f"embodiment component {name} = {value} is outside [0, 1]")
    used = tuple(name for name in COMPONENTS if name in components)
    return EmbodimentScore(100.0 * float(np.mean([components[n] for n in used])), used)
