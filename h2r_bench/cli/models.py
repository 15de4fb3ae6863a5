"""`h2r-bench models`: every registered model adapter, the modes it serves and its options.

    $ h2r-bench models
    $ h2r-bench run --model M --model-arg key=value     # options listed under each model, with what they take
"""

from __future__ import annotations

import argparse


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("models", help="list the model adapters, their modes and options", description=__doc__,
                                   formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from h2r_bench.errors import ModelError
    from h2r_bench.models.options import as_option
    from h2r_bench.models.registry import BUILTIN, RERUNNABLE, model_class, model_targets

    print("modes: h2r = human video + task text; hi2r = also the first robot frame\n")
    listed: dict[int, str] = {}  # id of an options table -> the model it was printed under
    for name, target in model_targets().items():
        try:
            cls = model_class(name)
            modes = ",".join(sorted(cls.modes))
            tags = [t for t, on in (("oracle", cls.uses_reference), ("privileged", cls.uses_privileged)) if on]
            about = cls.description + "".join(f" [{t}]" for t in tags)
            options = cls.options
        except ModelError as err:
            modes, about, options = "?", f"cannot load: {err}", {}
        origin = "built-in" if name in BUILTIN else f"plugin {target}"
        print(f"  {name:<20} {modes:<9} {about}  ({origin})")
        pad = " " * 33
        if options and id(options) in listed:
            print(f"{pad}--model-arg: the options of {listed[id(options)]}")
            continue
        listed[id(options)] = name
        for key, spec in options.items():
            option = as_option(spec)
            rerun = ""  # what `leaderboard verify --rerun` takes from a run record (else only from its own --model-arg)
            if option.from_record and name in RERUNNABLE:
                rerun = f" [rerun: from run.json{' if ' + ', '.join(option.record_choices) if option.record_choices else ''}]"
            print(f"{pad}--model-arg {key}=...  {option.describe()}: {option.help}{rerun}")
    return 0
