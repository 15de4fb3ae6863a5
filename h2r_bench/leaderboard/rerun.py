"""``leaderboard verify --rerun``: regenerate the predictions with a built-in model, never what a submission names.

The run record (``run.json`` beside the predictions) is the submitter's file. From it, verify takes only
the name of a model on the registry's allow-list (``h2r_bench.models.registry.RERUNNABLE``: built-in and
deterministic), the seed, and the options whose declarations let a run record set them
(``Option.from_record``: never an endpoint, a path, a key or a ``module:Class``). An option the record may
not set comes only from the maintainer's own command line (``verify --model-arg KEY=VALUE``); anything else
is *not rerun*, with the reason as a line of the record's evidence. The same run record names the model the
board's ``baseline`` and ``privileged`` tags come from (:func:`model_facts`), read in the registry.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from h2r_bench.errors import H2RError

MAX_SEED = 2**32 - 1


@dataclass(frozen=True)
class Plan:
    """A rerun verify may start: a built-in model, its checked options and the run's seed."""

    model: str
    options: dict[str, Any]
    seed: int


def _builtin(name: Any) -> bool:
    from h2r_bench.models.registry import BUILTIN, model_targets

    return isinstance(name, str) and name in BUILTIN and model_targets().get(name) == BUILTIN[name]


def check_cli_options(run_record: dict[str, Any] | None, cli_args: dict[str, str]) -> dict[str, Any]:
    """The maintainer's own ``--model-arg`` values, checked against the run record's model (``ModelError`` when
    they do not fit it); {} without any."""
    if not cli_args:
        return {}
    from h2r_bench.errors import ModelError
    from h2r_bench.models.registry import model_class

    name = (run_record or {}).get("model")
    if not _builtin(name):
        raise ModelError(f"--model-arg: the run record names no built-in model ({str(name)[:60]!r}) to take them")
    return model_class(name).check_options(cli_args)


def plan_rerun(run_record: dict[str, Any] | None, cli_options: dict[str, Any]) -> Plan | str:
    """The rerun to start, or why there is none (a line for the record's evidence)."""
    from h2r_bench.models.options import record_options
    from h2r_bench.models.registry import RERUNNABLE, model_class

    if run_record is None:
        return "not rerun: no run record beside the predictions names the model"
    name = run_record.get("model")
    if not (_builtin(name) and name in RERUNNABLE):
        return (f"not rerun: the run record's model {str(name)[:60]!r} is not a built-in deterministic model "
                f"(verify reruns only {', '.join(sorted(RERUNNABLE))})")
    given = run_record.get("model_args") or {}
    recorded = {k: v for k, v in given.items() if k not in cli_options} if isinstance(given, dict) else given
    accepted, refused = record_options(name, model_class(name).options, recorded)
    if refused:
        return f"not rerun: run.json's model_args: {'; '.join(refused[:3])}"
    seed = run_record.get("seed", 0)
    if type(seed) is not int or not 0 <= seed <= MAX_SEED:
        return f"not rerun: the run record's seed {str(seed)[:40]!r} is not an integer in [0, {MAX_SEED}]"
    return Plan(name, {**accepted, **cli_options}, seed)


def rerun_matches(plan: Plan, mode: str, ids: list[str], pred_dir: Path, split, device: str = "cpu"
                  ) -> tuple[str, list[str]]:
    """Regenerate every clip with ``plan`` in ``mode``; (evidence line, problems: the clips it does not regenerate).
    A model that cannot run here (weights, a stage) is a *not rerun* line, not a failure of the submission."""
    from h2r_bench.dataset.loader import PairedClipLoader
    from h2r_bench.models import ModelInput, load_model
    from h2r_bench.predictions import load_prediction
    from h2r_bench.protocol import clip_seed

    differ: list[str] = []
    try:
        model = load_model(plan.model, device=device, **plan.options)
        if mode not in model.modes:
            return f"not rerun: {plan.model} has no mode {mode}", []
        for batch in PairedClipLoader(split.root, batch_size=1, clip_ids=ids, with_labels=model.uses_privileged):
            inputs = ModelInput.from_batch(batch, mode, [clip_seed(plan.seed, c) for c in batch.clip_ids],
                                           with_reference=model.uses_reference, with_privileged=model.uses_privileged)
            videos = model.check_output(model.generate(inputs), inputs).cpu().numpy()
            for clip_id, video in zip(batch.clip_ids, videos, strict=True):
                if not np.array_equal(video, load_prediction(pred_dir, clip_id)):
                    differ.append(clip_id)
    except H2RError as err:
        return f"not rerun: {plan.model} cannot run here ({str(err).splitlines()[0][:200]})", []
    shown = ", ".join(f"{k}={v}" for k, v in sorted(plan.options.items()))
    if differ:
        return "", [f"mode: --rerun of {plan.model} in mode {mode} does not regenerate {len(differ)} clip(s): "
                    f"{', '.join(differ[:5])}"]
    return f"rerun: {plan.model}{f' ({shown})' if shown else ''} in mode {mode} regenerates every prediction frame " \
           "for frame", []


def model_facts(run_record: dict[str, Any] | None, sub: dict[str, Any], rerun: bool) -> dict[str, Any]:
    """What the board tags the entry with, from the run record's model in the registry (not the submission's claim):
    ``baseline`` for a built-in model whose name the evaluator's record agrees with, ``privileged`` where that
    model reads the split's labels (or the submission says so itself)."""
    from h2r_bench.models.registry import model_class, model_targets

    name = (run_record or {}).get("model")
    claimed = sub["metrics"]["model"].get("privileged") is True
    builtin = _builtin(name) and sub["metrics"]["model"].get("name") == name
    privileged = claimed or (builtin and model_class(name).uses_privileged)
    return {"name": name if isinstance(name, str) else None, "registered": isinstance(name, str) and
            name in model_targets(), "baseline": builtin, "privileged": bool(privileged), "rerun": rerun}
