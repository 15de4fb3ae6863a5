from importlib.metadata import EntryPoint

import numpy as np
import pytest
import torch

from h2r_bench.dataset.loader import PairedClipLoader
from h2r_bench.errors import ModelError
from h2r_bench.models import ModelInput, VideoModel, load_model, model_targets
from h2r_bench.baselines.trivial import CopyHuman
from h2r_bench.models import registry
from h2r_bench.splits import resolve_split


class Plugin(VideoModel):
    name = "plugin-model"
    description = "a third-party adapter"
    modes = frozenset({"h2r"})

    def generate(self, inputs: ModelInput) -> torch.Tensor:
        return torch.zeros_like(inputs.human)


def test_entry_point_models_are_found(monkeypatch):
    eps = [EntryPoint("plugin-model", f"{__name__}:Plugin", registry.ENTRY_POINT_GROUP),
           EntryPoint("broken", "no_such_module:Nope", registry.ENTRY_POINT_GROUP)]
    monkeypatch.setattr(registry, "entry_points", lambda group: [e for e in eps if e.group == group])
    assert {"copy-human", "first-frame", "ground-truth", "plugin-model", "broken"} <= set(model_targets())
    assert isinstance(load_model("plugin-model"), Plugin)
    with pytest.raises(ModelError, match="model 'broken': cannot load no_such_module:Nope"):
        load_model("broken")


@pytest.fixture(scope="module")
def batch():
    return next(iter(PairedClipLoader(resolve_split("sim-h2r/tiny").root, batch_size=2)))


def test_floors_see_only_what_their_mode_allows(batch):
    h2r = ModelInput.from_batch(batch, "h2r", [0, 1])
    assert h2r.first_robot_frame is None and h2r.reference_robot is None
    assert torch.equal(load_model("copy-human").generate(h2r), batch.human)
    hi2r = ModelInput.from_batch(batch, "hi2r", [0, 1])
    frozen = load_model("first-frame").generate(hi2r)
    assert frozen.shape == batch.robot.shape and torch.equal(frozen[:, 17], batch.robot[:, 0])
    oracle = load_model("ground-truth")
    assert oracle.uses_reference
    assert torch.equal(oracle.generate(ModelInput.from_batch(batch, "h2r", [0, 1], with_reference=True)), batch.robot)


def test_wrong_output_shape_is_an_error(batch):
    inputs = ModelInput.from_batch(batch, "h2r", [0, 1])
    model = load_model("copy-human")
    with pytest.raises(ModelError, match=r"returned \(2, 40, 224, 416, 3\)"):
        model.check_output(inputs.human[:, :40], inputs)
    assert np.array_equal(model.check_output(inputs.human, inputs).numpy(), batch.human.numpy())


def test_model_args_are_strings_that_the_options_parse():
    from h2r_bench.models import parse_model_args

    assert parse_model_args(["steps=20", "guidance=5.0", "weights=/w/dir", "full=true", "name="]) == {
        "steps": "20", "guidance": "5.0", "weights": "/w/dir", "full": "true", "name": ""}
    for bad in (["steps"], ["=3"], ["a=1", "a=2"]):
        with pytest.raises(ModelError):
            parse_model_args(bad)

    class Plugin(CopyHuman):  # a plugin's bare help strings: any JSON value, else the text
        options = {"steps": "sampling steps", "label": "free text"}

    assert Plugin(steps="20", label="x y").config == {"steps": 20, "label": "x y"}


def test_unknown_model_option_is_refused_with_a_hint():
    with pytest.raises(ModelError, match="takes no --model-arg"):
        load_model("copy-human", steps=3)

    class WithOptions(CopyHuman):
        options = {"steps": "sampling steps"}

    assert WithOptions(steps=3).config == {"steps": 3}
    with pytest.raises(ModelError, match="did you mean 'steps'"):
        WithOptions(step=3)
