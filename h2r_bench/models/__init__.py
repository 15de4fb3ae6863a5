"""Model adapters: the contract (`VideoModel`, `ModelInput`, `Option`) and the registry."""

from h2r_bench.models.base import MODES, Mode, ModelInput, VideoModel
from h2r_bench.models.options import Option, parse_model_args
from h2r_bench.models.registry import load_model, model_class, model_targets

__all__ = ["MODES", "Mode", "ModelInput", "Option", "VideoModel", "load_model", "parse_model_args", "model_class",
           "model_targets"]
