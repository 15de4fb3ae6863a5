"""Model options (``run --model-arg key=value``): one declaration per option, its type, range and help line.

An adapter declares ``options = {"steps": Option("sampling steps", int, minimum=1), ...}``; the same
declaration parses a command-line string (``"20"`` -> 20), checks a Python value given to the model
directly, prints in ``h2r-bench models`` and decides which options name a run's default folder
(``changes_output``). A bad value is one line naming the option, what it takes and what it got.

``from_record`` says whether a run record (``run.json``, written by whoever made the run) may set the option when
``leaderboard verify --rerun`` runs the model again: never for an endpoint, a path, a key or a ``module:Class``
(``record_choices`` narrows a free-text option to its built-in values); such an option comes only from the
maintainer's own command line (:func:`record_options`).
"""

from __future__ import annotations

import difflib
import hashlib
import json
import math
import os
from dataclasses import dataclass
from typing import Any

from h2r_bench.errors import ModelError

_TRUE, _FALSE = ("true", "1", "yes", "on"), ("false", "0", "no", "off")


@dataclass(frozen=True)
class Option:
    """One option: a help line, the value's type (int, float, bool, str; None: any JSON value) and its range."""

    help: str
    type: type | None = str
    choices: tuple[str, ...] = ()
    minimum: float | None = None
    maximum: float | None = None
    changes_output: bool = True  # False for settings that only change how (timeouts, caches), not what, it makes
    from_record: bool = False  # verify --rerun may take the value from a run record (see the module docstring)
    record_choices: tuple[str, ...] = ()  # with from_record: the only values a run record may give (built-in names)

    def describe(self) -> str:
        """What the option takes, in words: ``an integer >= 1``, ``one of mitty, full``, ``true or false``."""
        if self.choices:
            return f"one of {', '.join(self.choices)}"
        if self.type is bool:
            return "true or false"
        if self.type in (int, float):
            kind = "an integer" if self.type is int else "a number"
            if self.minimum is not None and self.maximum is not None:
                return f"{kind} in [{self.minimum:g}, {self.maximum:g}]"
            if self.minimum is not None:
                return f"{kind} >= {self.minimum:g}"
            return kind if self.maximum is None else f"{kind} <= {self.maximum:g}"
        return "text" if self.type is str else "a JSON value or text"

    def coerce(self, value: Any) -> Any:
        """``value`` (a command-line string or a Python value) as this option's type; ``ValueError`` if it is not."""
        if self.type is None:
            return _json_or_text(value) if isinstance(value, str) else value
        if self.type is bool:
            if isinstance(value, bool):
                return value
            if isinstance(value, str) and value.strip().lower() in _TRUE + _FALSE:
                return value.strip().lower() in _TRUE
            raise ValueError
        if self.type in (int, float):
            if isinstance(value, bool):
                raise ValueError
            if isinstance(value, str):
                value = int(value) if self.type is int else float(value)
            if self.type is int and not isinstance(value, int):
                raise ValueError
            if not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ValueError
            if (self.minimum is not None and value < self.minimum) or (self.maximum is not None and value > self.maximum):
                raise ValueError
            return float(value) if self.type is float else value
        if isinstance(value, os.PathLike):
            value = os.fspath(value)
        if not isinstance(value, str) or (self.choices and value not in self.choices):
            raise ValueError
        return value


def _json_or_text(raw: str) -> Any:
    try:
        return json.loads(raw)
    except json.JSONDecodeError:
        return raw


def as_option(spec: Option | str) -> Option:
    """A declared ``Option``, or a plugin's bare help string (any JSON value, as before options had types)."""
    return spec if isinstance(spec, Option) else Option(str(spec), None)


def check_options(model: str, options: dict[str, Option | str], config: dict[str, Any]) -> dict[str, Any]:
    """``config`` with every value parsed and checked against ``options``; ``ModelError`` (one line) otherwise."""
    unknown = [k for k in config if k not in options]
    if unknown:
        raise ModelError(unknown_options_message(model, unknown, options))
    out = {}
    for key, value in config.items():
        option = as_option(options[key])
        try:
            out[key] = option.coerce(value)
        except (TypeError, ValueError):
            raise ModelError(f"model {model}: {key} must be {option.describe()}, got {value!r} "
                             f"(--model-arg {key}=...: {option.help})") from None
    return out


def record_options(model: str, options: dict[str, Option | str], config: object) -> tuple[dict[str, Any], list[str]]:
    """Of a run record's ``model_args`` (``config``), the values ``verify --rerun`` may use, checked against the
    declarations, and one line per option it may not take from a record (empty when all may)."""
    if not isinstance(config, dict):
        return {}, [f"model_args is a {type(config).__name__}, not an object of options"]
    accepted: dict[str, Any] = {}
    refused: list[str] = []
    for key, value in config.items():
        option = options.get(key) if isinstance(key, str) else None
        shown = repr(value)[:60]
        if option is None:
            refused.append(f"{str(key)[:40]!r}: not an option of {model}")
        elif not isinstance(option, Option) or not option.from_record:
            refused.append(f"{key}={shown}: a run record may not set it (give it yourself with --model-arg {key}=...)")
        elif option.record_choices and value not in option.record_choices:
            refused.append(f"{key}={shown}: a run record may set only {', '.join(option.record_choices)} (give "
                           f"anything else yourself with --model-arg {key}=...)")
        else:
            try:
                accepted[key] = option.coerce(value)
            except (TypeError, ValueError):
                refused.append(f"{key}={shown}: must be {option.describe()}")
    return accepted, refused


def unknown_options_message(model: str, unknown: list[str], options: dict[str, Any]) -> str:
    if not options:
        return f"model {model} takes no --model-arg options; got {', '.join(unknown)}"
    hints = []
    for key in unknown:
        near = difflib.get_close_matches(key, list(options), n=1)
        hints.append(f"{key!r}" + (f" (did you mean {near[0]!r}?)" if near else ""))
    return (f"model {model}: unknown option {', '.join(hints)}; it takes {', '.join(sorted(options))} "
            "(`h2r-bench models` explains them)")


def output_tag(options: dict[str, Option | str], config: dict[str, Any]) -> str:
    """8 hex digits naming the options that change a model's output (sorted, as JSON), or "" when none is set."""
    shown = {k: v for k, v in sorted(config.items()) if as_option(options.get(k, "")).changes_output}
    if not shown:
        return ""
    return hashlib.sha256(json.dumps(shown, sort_keys=True, default=str).encode()).hexdigest()[:8]


def parse_model_args(pairs: list[str] | None) -> dict[str, str]:
    """``["steps=20", "weights=/w"]`` -> ``{"steps": "20", "weights": "/w"}``: the model's options parse the values."""
    options: dict[str, str] = {}
    for pair in pairs or []:
        key, sep, raw = pair.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ModelError(f"--model-arg takes key=value, got {pair!r}")
        if key in options:
            raise ModelError(f"--model-arg {key} given twice")
        options[key] = raw
    return options
