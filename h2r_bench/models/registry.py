"""Model registry: built-in adapters plus third-party ones from the ``h2r_bench.models`` entry-point group.

A third-party package registers ``my-model = "my_pkg.adapter:MyModel"`` under
``[project.entry-points."h2r_bench.models"]``; nothing is imported until the model is asked for.
"""

from __future__ import annotations

import difflib
import importlib
from importlib.metadata import entry_points

from h2r_bench.errors import ModelError
from h2r_bench.models.base import VideoModel

ENTRY_POINT_GROUP = "h2r_bench.models"

BUILTIN: dict[str, str] = {
    "copy-human": "h2r_bench.baselines.trivial:CopyHuman",
    "first-frame": "h2r_bench.baselines.trivial:FirstFrame",
    "ground-truth": "h2r_bench.baselines.trivial:GroundTruth",
    "edit-api": "h2r_bench.baselines.edit_api.adapter:EditAPI",
    "edit-api-masked": "h2r_bench.baselines.edit_api.adapter:EditAPIMasked",
    "mitty": "h2r_bench.baselines.mitty.adapter:Mitty",
    "masquerade": "h2r_bench.baselines.masquerade.model:Masquerade",
    "masquerade-gt-pose": "h2r_bench.baselines.masquerade.model:MasqueradeGTPose",
}

# Built-in models that are deterministic given their options, the clip and its seed: the only ones `leaderboard verify
# --rerun` runs again (with the options their declarations let a run record set, `options.record_options`). edit-api
# calls a remote service; third-party entry points are code a submitter chose.
RERUNNABLE: frozenset[str] = frozenset({"copy-human", "first-frame", "ground-truth", "masquerade", "masquerade-gt-pose",
                                        "mitty"})


def model_targets() -> dict[str, str]:
    """Every registered name -> ``module:attribute`` (built-ins win over entry points of the same name)."""
    targets = {ep.name: ep.value for ep in entry_points(group=ENTRY_POINT_GROUP)}
    targets.update(BUILTIN)
    return dict(sorted(targets.items()))


def model_class(name: str) -> type[VideoModel]:
    targets = model_targets()
    if name not in targets:
        near = difflib.get_close_matches(name, list(targets), n=3)
        hint = f" Did you mean {', '.join(near)}?" if near else ""
        raise ModelError(f"unknown model {name!r}.{hint} `h2r-bench models` lists them all.")
    module, _, attr = targets[name].partition(":")
    try:
        cls = getattr(importlib.import_module(module), attr)
    except (ImportError, AttributeError) as err:
        raise ModelError(f"model {name!r}: cannot load {targets[name]} ({err})") from err
    if not (isinstance(cls, type) and issubclass(cls, VideoModel)):
        raise ModelError(f"model {name!r}: {targets[name]} is not a h2r_bench.models.VideoModel subclass")
    return cls


def load_model(name: str, device: str = "cpu", **config) -> VideoModel:
    return model_class(name)(device=device, **config)
