"""Model options (issue 22): one declaration gives the type and range; a bad value is one line before any load."""

from __future__ import annotations

import pytest

from h2r_bench.cli.main import main
from h2r_bench.errors import ModelError
from h2r_bench.models import Option, model_class, model_targets
from h2r_bench.models.options import as_option


def test_every_built_in_option_declares_its_type():
    from h2r_bench.models.registry import BUILTIN

    for name in BUILTIN:
        for key, spec in model_class(name).options.items():
            assert isinstance(spec, Option) and spec.type is not None and spec.help, (name, key)


@pytest.mark.parametrize(("option", "raw", "value"), [
    (Option("steps", int, minimum=1), "20", 20),
    (Option("guidance", float, minimum=0), "5", 5.0),
    (Option("flag", bool), "false", False),
    (Option("mask", choices=("mitty", "full")), "full", "full"),
    (Option("a path"), "runs/train/x", "runs/train/x"),
    (Option("a prompt"), "123", "123"),  # text stays text
    (as_option("a plugin's bare help string"), "[1, 2]", [1, 2]),
])
def test_options_parse_command_line_text(option, raw, value):
    assert option.coerce(raw) == value and type(option.coerce(raw)) is type(value)


@pytest.mark.parametrize(("option", "raw"), [
    (Option("steps", int, minimum=1), "abc"), (Option("steps", int, minimum=1), "0"),
    (Option("steps", int, minimum=1), "2.5"), (Option("guidance", float), "nan"), (Option("flag", bool), "maybe"),
    (Option("attention", choices=("mitty", "full")), "causal"), (Option("down", float, minimum=0, maximum=1), "1.5"),
])
def test_bad_values_are_refused(option, raw):
    with pytest.raises(ValueError):
        option.coerce(raw)


@pytest.mark.parametrize(("model", "arg", "needle"), [
    ("mitty", "steps=abc", "model mitty: steps must be an integer >= 1, got 'abc'"),
    ("mitty", "attention=causal", "attention must be one of mitty, full"),
    ("ground-truth", "alter=upside-down", "alter must be one of none, reversed, shuffled, still"),
    ("edit-api", "retries=-1", "retries must be an integer >= 0"),
    ("masquerade", "physics=perhaps", "physics must be true or false"),
])
def test_a_bad_model_arg_is_one_line_before_the_model_loads(tmp_path, capsys, monkeypatch, model, arg, needle):
    cls = model_class(model)

    def never(self, *a, **k):
        raise AssertionError("the model was loaded before its options were checked")

    monkeypatch.setattr(cls, "__init__", never)
    argv = ["run", "--model", model, "--model-arg", arg, "--out", str(tmp_path / "run"), "--no-progress"]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert needle in err and len(err.splitlines()) == 1 and "Traceback" not in err, err
    assert not (tmp_path / "run").exists()


def test_default_out_names_the_options_that_change_the_output():
    from h2r_bench.runner import default_out

    mitty = model_class("mitty")
    assert mitty.output_tag({}) == ""
    tag = mitty.output_tag({"weights": "runs/train/smoke"})
    assert len(tag) == 8 and tag != mitty.output_tag({"weights": "runs/train/other"})
    assert mitty.output_tag({"steps": "20"}) == mitty.output_tag({"steps": 20})  # the parsed value names it
    edit = model_class("edit-api")
    assert edit.output_tag({"concurrency": 8, "timeout": 5}) == ""  # how it runs, not what it makes
    assert default_out("sim-h2r/tiny", "mitty", "h2r", tag).name == f"mitty-{tag}-h2r"
    assert default_out("sim-h2r/tiny", "copy-human", "h2r").as_posix() == "runs/sim-h2r_tiny/copy-human-h2r"
    assert default_out("sim-h2r/tiny", "my model/v2", "h2r").name == "my_model_v2-h2r"


def test_a_taken_out_folder_is_refused_before_the_model_loads(tmp_path, capsys, monkeypatch):
    """issue 22: `run --model mitty` into a finished run's folder says so at once, not after 19 s of loading."""
    import json

    monkeypatch.chdir(tmp_path)
    out = tmp_path / "runs" / "sim-h2r_tiny" / "mitty-h2r"
    out.mkdir(parents=True)
    (out / "run.json").write_text(json.dumps({"model": "mitty", "model_args": {}, "mode": "h2r"}))
    (out / "metrics.json").write_text("{}")
    cls = model_class("mitty")
    monkeypatch.setattr(cls, "__init__", lambda self, *a, **k: (_ for _ in ()).throw(AssertionError("loaded")))
    assert main(["run", "--model", "mitty", "--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert "a run is already here (finished, model mitty)" in err and "--resume" in err and len(err.splitlines()) == 1


def test_plugins_bare_help_strings_still_work():
    assert "copy-human" in model_targets()
    with pytest.raises(ModelError, match="did you mean 'steps'"):
        from h2r_bench.models.options import check_options

        check_options("plugin", {"steps": "sampling steps"}, {"step": 3})


def test_a_run_record_sets_only_the_options_declared_for_it():
    """issue 29: verify --rerun takes from run.json only what an option's declaration lets a record set."""
    from h2r_bench.models.options import Option, record_options

    options = {"steps": Option("steps", int, minimum=1, from_record=True), "path": Option("a file"),
               "stage": Option("a stage", from_record=True, record_choices=("builtin",)), "plugin": "a bare help line"}
    assert record_options("m", options, {"steps": "4", "stage": "builtin"}) == ({"steps": 4, "stage": "builtin"}, [])
    accepted, refused = record_options("m", options, {"path": "/etc/passwd", "stage": "os:abort", "plugin": 1,
                                                      "steps": 0, "other": 1})
    assert accepted == {} and len(refused) == 5
    assert refused[0].startswith("path='/etc/passwd': a run record may not set it")
    assert "may set only builtin" in refused[1] and "may not set it" in refused[2]
    assert "must be an integer >= 1" in refused[3] and "'other': not an option of m" in refused[4]
    assert record_options("m", options, ["steps"])[1] == ["model_args is a list, not an object of options"]
