"""Model adapters: the contract (`VideoModel`, `ModelInput`) and the registry."""

from h2r_bench.models.base import MODES, Mode, ModelInput, VideoModel, parse_model_args
from h2r_bench.models.registry import load_model, model_class, model_targets

__all__ = ["MODES", "Mode", "ModelInput", "VideoModel", "load_model", "parse_model_args", "model_class", "model_targets"]
