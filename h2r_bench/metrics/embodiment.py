"""Embodiment consistency: does the robot in the generated clip look like the reference robot?

Every component compares **the embodiment region**, not the whole frame (whole frames of one scene are alike
whatever the arm looks like: a human video scored 99.85 against its robot twin that way). In each of
``num_frames`` (8) frames evenly spaced over the clip, the box of the reference robot's mask is cut from the
generated and the reference frame alike (:func:`h2r_bench.metrics.arm_judge.embodiment_crops`); on a split without
masks, the box of where the reference robot video differs from the clip's human video
(:func:`h2r_bench.metrics.arm_judge.difference_masks`). Four components, each on [0, 1], higher = more alike, per clip:

* ``arm_similarity``: h2r-bench's own arm-appearance judge (:mod:`h2r_bench.metrics.arm_judge`), shipped with
  the package and trained on sim renders of the Panda and of the human hand; not the paper's component, and
  named as such everywhere. It is always available, so the embodiment score is never n/a.
* ``clip_similarity``: CLIP image embeddings (``transformers`` ``CLIPVisionModelWithProjection`` and its
  processor) of the paired crops, ``(cos + 1) / 2``. ``clip`` is a Hugging Face hub id (default
  ``openai/clip-vit-base-patch32``) or a local directory in the transformers format. A hub id resolves through
  the Hugging Face cache: downloaded there by the first evaluation that can reach the hub, read from there
  offline afterwards; with ``HF_HUB_OFFLINE=1`` (the user's choice: h2r-bench never sets it) and nothing cached it
  is n/a with the command that provides it, and the reason says whether the variable was set.
* ``dreamsim_similarity``: ``1 - DreamSim distance`` of the paired crops, through the ``dreamsim`` package's own
  loader (``dreamsim(pretrained=True, cache_dir=...)``; ``pip install 'h2r-bench[embodiment]'``), its weights in
  ``<cache home>/weights/dreamsim`` (or ``dreamsim``'s argument): fetched there by the package itself when
  missing and the network is allowed (not under ``HF_HUB_OFFLINE=1``, the project's "no downloads" switch).
* ``human_score``: read from a CSV (``clip_id,score``) or JSON (``{clip_id: score}``) file, or from an expert
  study's scores file.

The embodiment score is ``100 x`` the mean of the components used, reported with their names. A component that
cannot load is reported unavailable by :meth:`EmbodimentScorer.status_by_component` (where it looked, why, and
the exact command or flag that provides it) and left out of every score; it is never silently replaced.
``clip="off"`` / ``dreamsim="off"`` leave a component out on purpose. Optional ``h2r_weights.json``
(``{"label": "..."}``) in a local weights directory names the weights in the output.
"""

from __future__ import annotations

import contextlib
import csv
import importlib.util
import io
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
from h2r_bench.metrics.registry import EMBODIMENT_COMPONENTS

ARM = "arm_similarity"
CLIP = "clip_similarity"
DREAMSIM = "dreamsim_similarity"
HUMAN = "human_score"
COMPONENTS = EMBODIMENT_COMPONENTS  # (ARM, CLIP, DREAMSIM, HUMAN)
SHORT = {ARM: "arm", CLIP: "CLIP", DREAMSIM: "DreamSim", HUMAN: "human"}  # how the board names them

DEFAULT_CLIP = "openai/clip-vit-base-patch32"
OFF = "off"
WEIGHTS_ROOT_ENV = "H2R_BENCH_WEIGHTS"
WEIGHTS_LABEL_FILE = "h2r_weights.json"
DEFAULT_NUM_FRAMES = 8
CROP_SIZE = 224  # crops handed to CLIP's and DreamSim's own preprocessing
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


def default_dreamsim_dir() -> Path:
    return weights_root() / "dreamsim"


def offline() -> bool:
    """``HF_HUB_OFFLINE`` set by the user: the switch for "download nothing" (Hugging Face and DreamSim alike).

    h2r-bench never sets it itself (importing it changes no environment variable): without it, a component whose
    weights are not cached is fetched.
    """
    return os.environ.get("HF_HUB_OFFLINE", "").strip().lower() in ("1", "true", "yes", "on")


def offline_setting() -> str:
    """What the user set, in words for an n/a reason: ``HF_HUB_OFFLINE=1 is set in your environment`` or that it is
    not set (so the network was tried)."""
    value = os.environ.get("HF_HUB_OFFLINE")
    if offline():
        return f"HF_HUB_OFFLINE={value} is set in your environment, so nothing is downloaded (unset it to fetch)"
    if value is None:
        return "HF_HUB_OFFLINE is not set, so the download was tried"
    return f"HF_HUB_OFFLINE={value!r} does not mean offline, so the download was tried"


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
    """Make torch.hub downloads raise while a third-party model loads offline; keep its prints off stdout."""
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


def _paired_similarity(a: torch.Tensor, b: torch.Tensor) -> float:
    a, b = (torch.nn.functional.normalize(x.to(torch.float64), dim=-1) for x in (a, b))
    return float((((a * b).sum(-1) + 1.0) / 2.0).clamp(0.0, 1.0).mean())


# --------------------------------------------------------------------------------------------------
# Components


class _ArmComponent:
    def __init__(self, weights: Path | None, device: torch.device):
        self.weights, self.device, self.net = weights, device, None

    def check(self) -> ComponentStatus:
        from h2r_bench.errors import H2RError
        from h2r_bench.metrics.arm_judge import WEIGHTS, load

        path = Path(self.weights or WEIGHTS)
        try:
            self.net = load(path).to(self.device)
        except H2RError as err:
            return ComponentStatus(ARM, False, path=str(path), reason=str(err),
                                   how_to_fix="reinstall h2r-bench, or retrain: python -m h2r_bench.metrics.train_arm_judge")
        import hashlib

        shipped = path.resolve() == WEIGHTS.resolve()
        digest = hashlib.sha256(path.read_bytes()).hexdigest()[:16]
        label = f"h2r-bench arm judge ({'shipped' if shipped else path}, sha256 {digest})"
        # the shipped file by its place in the package: a record does not depend on where h2r-bench is installed
        where = f"h2r_bench/metrics/weights/{WEIGHTS.name}" if shipped else str(path)
        return ComponentStatus(ARM, True, weights=label, path=where)

    def similarity(self, pred: np.ndarray, ref: np.ndarray) -> float:
        from h2r_bench.metrics.arm_judge import similarity

        size = self.net.config.size
        if pred.shape[1] != size:
            import cv2

            pred = np.stack([cv2.resize(f, (size, size), interpolation=cv2.INTER_AREA) for f in pred])
            ref = np.stack([cv2.resize(f, (size, size), interpolation=cv2.INTER_AREA) for f in ref])
        return similarity(self.net, pred, ref)


class _ClipComponent:
    def __init__(self, source: str | Path | None, device: torch.device):
        self.source = DEFAULT_CLIP if source is None else source
        self.device, self.model, self.processor, self.folder = device, None, None, None

    def how_to(self) -> str:
        return (f"run one evaluation with network access (CLIP is fetched into the Hugging Face cache), or "
                f"`hf download {DEFAULT_CLIP}` on a machine with internet and copy its cache, or pass "
                "--clip-weights DIR (a CLIPModel.save_pretrained directory)")

    def check(self) -> ComponentStatus:
        if importlib.util.find_spec("transformers") is None:
            return ComponentStatus(CLIP, False, reason="transformers is not installed", how_to_fix="pip install transformers")
        local = Path(str(self.source)).expanduser()
        if local.is_dir() or isinstance(self.source, Path) or str(self.source).startswith((".", "/", "~")):
            return self._check_local(local)
        return self._check_hub(str(self.source))

    def _check_local(self, d: Path) -> ComponentStatus:
        missing = [f for f in ("config.json", "preprocessor_config.json") if not (d / f).is_file()]
        if not any((d / f).is_file() for f in ("model.safetensors", "model.safetensors.index.json", "pytorch_model.bin")):
            missing.append("model.safetensors (or pytorch_model.bin)")
        if missing:
            what = "no such directory" if not d.is_dir() else "missing " + ", ".join(missing)
            return ComponentStatus(CLIP, False, path=str(d), reason=what, how_to_fix=self.how_to())
        self.folder = d
        return ComponentStatus(CLIP, True, weights=_weights_label(d), path=str(d))

    def _check_hub(self, repo: str) -> ComponentStatus:
        from huggingface_hub import snapshot_download
        from huggingface_hub.errors import HfHubHTTPError, LocalEntryNotFoundError

        patterns = ["config.json", "preprocessor_config.json", "*.safetensors", "*.json"]
        try:  # cached: no network at all, whatever HF_HUB_OFFLINE says
            folder = Path(snapshot_download(repo, allow_patterns=patterns, local_files_only=True))
        except (LocalEntryNotFoundError, OSError, ValueError):
            folder = None
        if folder is None or not (folder / "config.json").is_file():
            if offline():
                return ComponentStatus(CLIP, False, path=repo, how_to_fix=self.how_to(),
                                       reason=f"{repo} is not in the Hugging Face cache; {offline_setting()}")
            try:
                folder = Path(snapshot_download(repo, allow_patterns=patterns))
            except (HfHubHTTPError, OSError, ValueError) as err:
                first = str(err).strip().splitlines()[0][:200] if str(err).strip() else type(err).__name__
                return ComponentStatus(CLIP, False, path=repo, how_to_fix=self.how_to(),
                                       reason=f"could not fetch {repo} into the Hugging Face cache ({first}); "
                                       f"{offline_setting()}")
        status = self._check_local(folder)
        if not status.available:
            return ComponentStatus(CLIP, False, path=repo, reason=f"the cached {repo} is incomplete ({status.reason})",
                                   how_to_fix=self.how_to())
        return ComponentStatus(CLIP, True, weights=f"{repo} (Hugging Face cache, snapshot {folder.name[:12]})",
                               path=str(folder))

    def _load(self) -> None:
        from transformers import CLIPImageProcessor, CLIPVisionModelWithProjection
        from transformers.utils import logging as hf_logging

        verbosity = hf_logging.get_verbosity()
        hf_logging.set_verbosity_error()  # a full CLIPModel directory has text weights this class ignores
        try:
            with _no_downloads(CLIP, self.folder):
                model, info = CLIPVisionModelWithProjection.from_pretrained(
                    self.folder, local_files_only=True, output_loading_info=True)
                processor = CLIPImageProcessor.from_pretrained(self.folder, local_files_only=True)
        finally:
            hf_logging.set_verbosity(verbosity)
        if info.get("missing_keys"):
            raise WeightsUnavailableError(CLIP, self.folder,
                                          f"the checkpoint lacks {sorted(info['missing_keys'])[:5]}: not a CLIP vision model")
        self.model, self.processor = model.eval().requires_grad_(False).to(self.device), processor

    @torch.inference_mode()
    def similarity(self, pred: np.ndarray, ref: np.ndarray) -> float:
        if self.model is None:
            self._load()
        pixels = self.processor(images=list(pred) + list(ref), return_tensors="pt")["pixel_values"]
        embeds = self.model(pixel_values=pixels.to(self.device)).image_embeds
        return _paired_similarity(embeds[: len(pred)], embeds[len(pred):])


class _DreamSimComponent:
    def __init__(self, directory: Path | None, device: torch.device, dreamsim_type: str):
        if dreamsim_type not in DREAMSIM_REQUIRED:
            raise ValueError(f"dreamsim_type must be one of {sorted(DREAMSIM_REQUIRED)}, got {dreamsim_type!r}")
        self.directory = Path(directory) if directory else default_dreamsim_dir()
        self.device, self.dreamsim_type = device, dreamsim_type
        self.model = self.preprocess = None

    def how_to(self) -> str:
        return (f"pip install 'h2r-bench[embodiment]' (dreamsim=={DREAMSIM_VERSION}); then run one evaluation with "
                "network access and HF_HUB_OFFLINE unset (dreamsim fetches its weights itself), or on a machine with "
                f"internet `python -c \"from dreamsim import dreamsim; dreamsim(pretrained=True, device='cpu', "
                f"cache_dir='{self.directory}', dreamsim_type='{self.dreamsim_type}')\"` and copy that folder here "
                "(or pass --dreamsim-weights DIR)")

    def check(self) -> ComponentStatus:
        d = self.directory
        if not _dreamsim_installed():
            return ComponentStatus(DREAMSIM, False, path=str(d), reason="the dreamsim package is not installed",
                                   how_to_fix=self.how_to())
        missing = [f for f in DREAMSIM_REQUIRED[self.dreamsim_type] if not (d / f).is_file()]
        if missing and not offline():
            try:  # the package's own loader fetches what is missing into its cache directory
                self._load(allow_downloads=True)
                missing = [f for f in DREAMSIM_REQUIRED[self.dreamsim_type] if not (d / f).is_file()]
            except Exception as err:  # whatever the package or the network raises: reported, never fatal
                first = str(err).strip().splitlines()[0][:200] if str(err).strip() else type(err).__name__
                return ComponentStatus(DREAMSIM, False, path=str(d), how_to_fix=self.how_to(),
                                       reason=f"dreamsim could not fetch its weights into {d} ({first}); "
                                       f"{offline_setting()}")
        if missing:
            what = "no such directory" if not d.is_dir() else "missing " + ", ".join(missing)
            if offline():
                what += f" ({offline_setting()})"
            return ComponentStatus(DREAMSIM, False, path=str(d), reason=what, how_to_fix=self.how_to())
        return ComponentStatus(DREAMSIM, True, weights=f"{_weights_label(d)} ({self.dreamsim_type})", path=str(d))

    def _load(self, allow_downloads: bool = False) -> None:
        import dreamsim

        guard = contextlib.nullcontext() if allow_downloads else _no_downloads(DREAMSIM, self.directory)
        with guard, contextlib.redirect_stdout(sys.stderr):
            model, preprocess = dreamsim.dreamsim(pretrained=True, device=str(self.device), cache_dir=str(self.directory),
                                                  dreamsim_type=self.dreamsim_type)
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


def _dreamsim_installed() -> bool:
    return sys.modules.get("dreamsim") is not None or importlib.util.find_spec("dreamsim") is not None


MAX_SCORES_BYTES = 16 * 2**20  # one score per clip: far more than any split needs


def load_human_scores(path: str | Path) -> dict[str, float]:
    """``{clip_id: score}`` from a CSV (header ``clip_id,score``) or JSON object; scores finite in [0, 1]."""
    path = Path(path)
    if not path.is_file():
        raise ScoreFileError(path, "no such file; give a CSV (clip_id,score) or JSON {clip_id: score}")
    pairs: list[tuple[str, object]] = []
    if path.suffix.lower() not in (".json", ".csv"):
        raise ScoreFileError(path, f"unknown suffix {path.suffix!r}: use .csv or .json")
    from h2r_bench import safejson

    try:
        raw = safejson.read_capped(path, MAX_SCORES_BYTES)  # a user's file: bounded before it is read
        if path.suffix.lower() == ".json":
            data = safejson.loads(raw)
            if not isinstance(data, dict):
                raise ScoreFileError(path, f"expected a JSON object {{clip_id: score}}, got {type(data).__name__}")
            pairs = list(data.items())
        else:
            reader = csv.DictReader(io.StringIO(raw.decode("utf-8"), newline=""))
            if not reader.fieldnames or not {"clip_id", "score"} <= set(reader.fieldnames):
                raise ScoreFileError(path, f"the CSV header must name clip_id and score, got {reader.fieldnames}")
            pairs = [(row["clip_id"], row["score"]) for row in reader]
    except safejson.JSONProblems as err:
        raise ScoreFileError(path, err.problems[0].removeprefix("(file): ")) from None
    except (OSError, UnicodeDecodeError, csv.Error) as err:
        raise ScoreFileError(path, f"cannot read it ({err})") from None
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
    """Per-clip embodiment components over the embodiment crops; see the module docstring for the recipe.

    ``clip``: hub id or local directory (default ``openai/clip-vit-base-patch32``; ``"off"``: left out);
    ``dreamsim``: DreamSim's cache directory (default ``<cache home>/weights/dreamsim``; ``"off"``); ``arm``: the
    arm judge's weights (default: shipped); ``human_scores``: a CSV/JSON file, a mapping, or None; ``split``: the
    split whose robot masks place the crops (None: whole frames). Models load on the first :meth:`score`.
    """

    group = "embodiment"
    thread = "main"  # its models run in the evaluator's main thread, beside the I3D forward

    def __init__(
        self,
        clip: str | Path | None = None,
        dreamsim: str | Path | None = None,
        human_scores: Path | Mapping[str, float] | None = None,
        *,
        split=None,
        arm: Path | None = None,
        device: str | torch.device = "cpu",
        num_frames: int | None = DEFAULT_NUM_FRAMES,
        dreamsim_type: str = "ensemble",
    ):
        device = torch.device(device)
        self.num_frames = num_frames
        self.split = split
        self._masks = split is not None and _has_masks(split)
        self._arm = _ArmComponent(arm, device)
        self._clip = None if str(clip) == OFF else _ClipComponent(clip, device)
        self._dreamsim = None if str(dreamsim) == OFF else _DreamSimComponent(
            None if dreamsim is None else Path(dreamsim), device, dreamsim_type)
        if isinstance(human_scores, Mapping):  # already loaded, e.g. from an expert-study scores file
            self._human_path, self._human = Path("<expert study scores>"), dict(human_scores)
        else:
            self._human_path = Path(human_scores) if human_scores else None
            self._human = load_human_scores(self._human_path) if self._human_path else None
        left_out = lambda name: ComponentStatus(name, False, reason="left out (off)", how_to_fix="leave the flag out")  # noqa: E731
        self._status = {ARM: self._arm.check(),
                        CLIP: self._clip.check() if self._clip else left_out(CLIP),
                        DREAMSIM: self._dreamsim.check() if self._dreamsim else left_out(DREAMSIM),
                        HUMAN: self._human_status()}

    @classmethod
    def from_config(cls, split, config) -> EmbodimentScorer:
        return cls(config.clip_weights, config.dreamsim_weights, config.human_scores, split=split, device=config.device)

    def _human_status(self) -> ComponentStatus:
        if self._human_path is None:
            return ComponentStatus(HUMAN, False, reason="no human score file given",
                                   how_to_fix="pass human_scores=FILE (CSV clip_id,score or JSON {clip_id: score})")
        return ComponentStatus(HUMAN, True, weights=f"{len(self._human)} clips rated", path=str(self._human_path))

    def status_by_component(self) -> dict[str, dict]:
        """Per component: ``available`` and ``weights``/``path``, or ``reason``, ``path``, ``how_to_fix``; plus how
        the crops were placed (``crops``)."""
        out = {name: self._status[name].to_dict() for name in COMPONENTS}
        where = ("reference robot mask boxes" if self._masks else "whole frames (no split given)" if self.split is None
                 else "boxes where the reference robot video differs from the human video (the split has no robot masks)")
        out["crops"] = {"available": True, "weights": where}
        return out

    def status(self) -> str | None:
        """None when some component is available (the evaluator's scorer protocol), else why none is."""
        return None if self.available() else "no embodiment component available"

    @property
    def names(self) -> list[str]:
        return self.available()

    def available(self) -> list[str]:
        return [name for name in COMPONENTS if self._status[name].available]

    def crops(self, clip_id: str, pred: np.ndarray, ref: np.ndarray, masks: np.ndarray | None = None,
              size: int = CROP_SIZE) -> tuple[np.ndarray, np.ndarray]:
        """The paired embodiment crops of the sampled frames (see :func:`~h2r_bench.metrics.arm_judge.embodiment_crops`);
        ``masks`` (T, H, W) bool: the reference robot's, read from the split when not given."""
        from h2r_bench.metrics.arm_judge import difference_masks, embodiment_crops

        if masks is None and self._masks:
            from h2r_bench.dataset.layout import load_extras

            masks = load_extras(self.split.root, clip_id, keys=("robot_mask",))["robot_mask"]
        elif masks is None and self.split is not None:  # no masks: where the reference differs from the human video
            from h2r_bench.dataset.layout import HUMAN_KEY

            masks = difference_masks(ref, self._reader().video(clip_id, key=HUMAN_KEY))
        return embodiment_crops(pred, ref, masks, sample_frames(len(pred), self.num_frames), size)

    def _reader(self):
        if getattr(self, "_dataset", None) is None:
            from h2r_bench.dataset.loader import PairedClipDataset

            self._dataset = PairedClipDataset(self.split.root)
        return self._dataset

    def score(self, clip_id: str, pred: torch.Tensor | np.ndarray, ref: torch.Tensor | np.ndarray,
              masks: np.ndarray | None = None) -> dict[str, float]:
        """``{component: similarity in [0, 1]}`` for every available component, for one clip."""
        pred, ref = _as_clip(pred, "pred"), _as_clip(ref, "ref")
        if pred.shape != ref.shape:
            raise ValueError(f"pred {pred.shape} and ref {ref.shape} must have the same shape")
        out: dict[str, float] = {}
        models = [n for n in (ARM, CLIP, DREAMSIM) if self._status[n].available]
        if models:
            a, b = self.crops(clip_id, pred, ref, masks)
            for name, component in ((ARM, self._arm), (CLIP, self._clip), (DREAMSIM, self._dreamsim)):
                if name in models:
                    out[name] = component.similarity(a, b)
        if self._human is not None:
            if clip_id not in self._human:
                raise ScoreFileError(self._human_path, f"no score for clip {clip_id!r}; add it or drop the file")
            out[HUMAN] = self._human[clip_id]
        return out


def _has_masks(split) -> bool:
    from h2r_bench.dataset.layout import extras_path

    ids = split.clip_ids
    if not ids or not extras_path(split.root, ids[0]).is_file():
        return False
    with np.load(extras_path(split.root, ids[0]), allow_pickle=False) as data:
        return "robot_mask" in data.files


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
