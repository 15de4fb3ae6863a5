"""``h2r-bench models``: every registered model adapter and the modes it serves.

    $ h2r-bench models
    $ h2r-bench run --model M --model-arg key=value     # options listed under each model
"""

from __future__ import annotations

import argparse


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("models", help="list the model adapters and their modes", description=__doc__,
                                   formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from h2r_bench.errors import ModelError
    from h2r_bench.models.registry import BUILTIN, model_class, model_targets

    print("modes: h2r = human video + task text; hi2r = also the first robot frame\n")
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
        for key, help_text in options.items():
            print(f"  {'':<20} {'':<9}   --model-arg {key}=...  {help_text}")
    return 0
