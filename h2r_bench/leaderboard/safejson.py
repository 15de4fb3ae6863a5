"""Parse untrusted submission files: JSON only, bounded in size and depth, strict about numbers and keys.

Every check that the standard ``json`` module would let through is made here, before or while
parsing, so that a hostile file costs at most ``MAX_BYTES`` of memory and never reaches Python's
recursion limit:

* size: the file is ``stat``-ed and read with a cap before anything is decoded;
* depth: brackets outside strings are counted (vectorised) before ``json.loads`` sees the text;
* ``NaN``, ``Infinity`` and numbers that overflow a float (``1e999``) are rejected;
* duplicate keys in one object are rejected (``json`` silently keeps the last one).

Problems are reported with the dotted path of the field, e.g. ``metrics.per_clip[2].psnr: NaN ...``.
Nothing from a submission is ever executed or unpickled.
"""

from __future__ import annotations

import json
import math
import os
import re
from pathlib import Path
from typing import Any

import numpy as np

MAX_BYTES = 32 * 1024 * 1024
MAX_DEPTH = 32

# A JSON string, with escapes; the unrolled form keeps the regex engine linear.
_STRING = re.compile(rb'"[^"\\]*(?:\\.[^"\\]*)*"', re.DOTALL)


class JSONProblems(ValueError):
    """The text is not acceptable JSON; ``problems`` names each field (or position) at fault."""

    def __init__(self, problems: list[str]):
        self.problems = problems
        super().__init__("; ".join(problems))


class _NonFinite:
    """Stand-in for a number JSON should not hold; reported with its path after parsing."""

    __slots__ = ("text",)

    def __init__(self, text: str):
        self.text = text


class _KeyedDict(dict):
    """A parsed object that remembers which of its keys appeared more than once."""

    __slots__ = ("duplicates",)


def _pairs_hook(pairs: list[tuple[str, Any]]) -> dict:
    obj = _KeyedDict()
    dups = []
    for key, value in pairs:
        if key in obj and key not in dups:
            dups.append(key)
        obj[key] = value
    obj.duplicates = dups
    return obj


def _parse_float(text: str) -> float | _NonFinite:
    value = float(text)
    return value if math.isfinite(value) else _NonFinite(text)


def _parse_constant(text: str) -> _NonFinite:
    return _NonFinite(text)


def max_depth(data: bytes) -> int:
    """Deepest nesting of ``[``/``{`` in JSON text (brackets inside strings do not count)."""
    stripped = _STRING.sub(b"", data)
    codes = np.frombuffer(stripped, dtype=np.uint8)
    steps = np.zeros(codes.shape, dtype=np.int64)
    steps[(codes == ord("[")) | (codes == ord("{"))] = 1
    steps[(codes == ord("]")) | (codes == ord("}"))] = -1
    return int(np.cumsum(steps).max(initial=0))


def join_path(path: str, key: str | int) -> str:
    if isinstance(key, int):
        return f"{path}[{key}]"
    return f"{path}.{key}" if path else key


def _walk(node: Any, path: str, problems: list[str]) -> Any:
    """Report duplicate keys and non-finite numbers by path; return the tree with plain dicts."""
    if isinstance(node, _KeyedDict):
        for key in node.duplicates:
            problems.append(f"{join_path(path, key)}: duplicate key {key!r} in one JSON object (keep exactly one)")
        return {key: _walk(value, join_path(path, key), problems) for key, value in node.items()}
    if isinstance(node, list):
        return [_walk(value, join_path(path, i), problems) for i, value in enumerate(node)]
    if isinstance(node, _NonFinite):
        problems.append(
            f"{path or '(top level)'}: {node.text} is not a finite number (NaN and Infinity are not allowed; "
            "a metric that could not be computed has value null and a reason)"
        )
        return None
    return node


def loads(data: bytes, *, max_depth_allowed: int = MAX_DEPTH) -> Any:
    """Parse ``data`` strictly; raise ``JSONProblems`` naming every field at fault."""
    if len(data) > MAX_BYTES:
        raise JSONProblems([f"(file): {len(data)} bytes is over the {MAX_BYTES // 2**20} MiB limit"])
    depth = max_depth(data)
    if depth > max_depth_allowed:
        raise JSONProblems([f"(file): JSON nested {depth} levels deep; at most {max_depth_allowed} are allowed"])
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as err:
        raise JSONProblems([f"(file): not UTF-8 text ({err.reason} at byte {err.start})"]) from None
    try:
        tree = json.loads(
            text, object_pairs_hook=_pairs_hook, parse_float=_parse_float, parse_constant=_parse_constant
        )
    except json.JSONDecodeError as err:
        raise JSONProblems([f"(file): not valid JSON: {err.msg} at line {err.lineno} column {err.colno}"]) from None
    except (ValueError, RecursionError) as err:  # e.g. an integer with more digits than Python converts
        raise JSONProblems([f"(file): not acceptable JSON: {err}"]) from None
    problems: list[str] = []
    tree = _walk(tree, "", problems)
    if problems:
        raise JSONProblems(problems)
    return tree


def read_capped(path: str | Path, limit: int = MAX_BYTES) -> bytes:
    """Read at most ``limit`` bytes of ``path``; raise ``JSONProblems`` if it is larger (checked first by stat)."""
    path = Path(path)
    size = os.stat(path).st_size
    if size > limit:
        raise JSONProblems([f"(file): {size} bytes is over the {limit // 2**20} MiB limit (checked before parsing)"])
    with open(path, "rb") as f:
        data = f.read(limit + 1)
    if len(data) > limit:  # grew since stat, or not a regular file
        raise JSONProblems([f"(file): more than {limit} bytes, over the {limit // 2**20} MiB limit"])
    return data


def load_path(path: str | Path) -> Any:
    """Read and parse a JSON file under the size, depth, number and key rules above."""
    return loads(read_capped(path))
