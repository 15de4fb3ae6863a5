"""Parse untrusted JSON files (submissions, study answers and scores, manifests): JSON only, bounded in size and
depth, strict about numbers and keys. An IO helper below every reader of such files (the leaderboard and the
expert study both use it).

Every check that the standard ``json`` module would let through is made here, before or while
parsing, so that a hostile file costs at most ``MAX_BYTES`` of memory and never reaches Python's
recursion limit:

* size: the file is ``stat``-ed and read with a cap before anything is decoded;
* depth and number of values: brackets and commas outside strings are counted (vectorised) before
  ``json.loads`` sees the text;
* ``NaN``, ``Infinity`` and numbers that overflow a float (``1e999``) are rejected;
* duplicate keys in one object are rejected (``json`` silently keeps the last one);
* more than ``MAX_VALUES`` JSON values are rejected before the schema has to look at them.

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
MAX_VALUES = 500_000  # 10,000 clips x 20 fields is 200,000

# A JSON string, with escapes; the unrolled form keeps the regex engine linear.
_STRING = re.compile(rb'"[^"\\]*(?:\\.[^"\\]*)*"', re.DOTALL)


class JSONProblems(ValueError):
    """The text is not acceptable JSON; ``problems`` names each field (or position) at fault."""

    def __init__(self, problems: list[str]):
        self.problems = problems
        super().__init__("; ".join(problems))


class _NonFinite:
    """Stand-in for a NaN/Infinity literal; reported with its path after parsing."""

    __slots__ = ("text",)

    def __init__(self, text: str):
        self.text = text


def structure(data: bytes) -> tuple[int, int]:
    """(deepest ``[``/``{`` nesting, an upper bound on the number of JSON values) of JSON text;
    brackets and commas inside strings do not count. Vectorised, so it is cheap on 32 MiB."""
    codes = np.frombuffer(_STRING.sub(b'""', data), dtype=np.uint8)
    opening = (codes == ord("[")) | (codes == ord("{"))
    steps = opening.astype(np.int64) - ((codes == ord("]")) | (codes == ord("}")))
    depth = int(np.cumsum(steps).max(initial=0))
    return depth, int(opening.sum() + (codes == ord(",")).sum() + 1)


def max_depth(data: bytes) -> int:
    """Deepest nesting of ``[``/``{`` in JSON text (brackets inside strings do not count)."""
    return structure(data)[0]


def join_path(path: str, key: str | int) -> str:
    if isinstance(key, int):
        return f"{path}[{key}]"
    return f"{path}.{key}" if path else key


def _finite_problem(path: str, text: str) -> str:
    return (f"{path or '(top level)'}: {text} is not a finite number (NaN and Infinity are not allowed; "
            "a metric that could not be computed has value null and a reason)")


def _count_and_scan(tree: Any, limit: int) -> tuple[int, bool]:
    """(number of JSON values up to ``limit + 1``, whether any number is not finite); iterative."""
    stack, count, bad = [tree], 0, False
    while stack and count <= limit:
        node = stack.pop()
        count += 1
        kind = type(node)
        if kind is dict:
            stack.extend(node.values())
        elif kind is list:
            stack.extend(node)
        elif kind is _NonFinite or (kind is float and not math.isfinite(node)):
            bad = True
    return count, bad


def _walk(node: Any, path: str, dups: dict[int, tuple[dict, list[str]]], problems: list[str]) -> None:
    """Report duplicate keys and non-finite numbers by path (depth is bounded by ``MAX_DEPTH``)."""
    if type(node) is dict:
        for key in dups.get(id(node), (None, ()))[1]:
            problems.append(f"{join_path(path, key)}: duplicate key {key!r} in one JSON object (keep exactly one)")
        for key, value in node.items():
            _walk(value, join_path(path, key), dups, problems)
    elif type(node) is list:
        for i, value in enumerate(node):
            _walk(value, join_path(path, i), dups, problems)
    elif type(node) is _NonFinite:
        problems.append(_finite_problem(path, node.text))
    elif type(node) is float and not math.isfinite(node):
        problems.append(_finite_problem(path, f"a number too large for a 64-bit float (read as {node})"))


def loads(data: bytes, *, max_depth_allowed: int = MAX_DEPTH, max_values: int = MAX_VALUES) -> Any:
    """Parse ``data`` strictly; raise ``JSONProblems`` naming every field at fault."""
    if len(data) > MAX_BYTES:
        raise JSONProblems([f"(file): {len(data)} bytes is over the {MAX_BYTES // 2**20} MiB limit"])
    if data.count(b",") + data.count(b"[") + data.count(b"{") > 8 * max_values:  # C-speed first look
        raise JSONProblems([f"(file): more than {max_values} JSON values; a submission has far fewer"])
    depth, values = structure(data)
    if depth > max_depth_allowed:
        raise JSONProblems([f"(file): JSON nested {depth} levels deep; at most {max_depth_allowed} are allowed"])
    if values > 2 * max_values:  # a loose bound before parsing; the exact count follows it
        raise JSONProblems([f"(file): more than {max_values} JSON values; a submission has far fewer"])
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as err:
        raise JSONProblems([f"(file): not UTF-8 text ({err.reason} at byte {err.start})"]) from None
    dups: dict[int, tuple[dict, list[str]]] = {}  # id(object) -> (object, keys seen twice); holding the
    # object keeps its id from being reused by a later one

    def pairs_hook(pairs: list[tuple[str, Any]]) -> dict:
        obj = dict(pairs)
        if len(obj) != len(pairs):
            seen: set[str] = set()
            dups[id(obj)] = (obj, list(dict.fromkeys(k for k, _ in pairs if k in seen or seen.add(k))))
        return obj

    try:
        tree = json.loads(text, object_pairs_hook=pairs_hook, parse_constant=_NonFinite)
    except json.JSONDecodeError as err:
        raise JSONProblems([f"(file): not valid JSON: {err.msg} at line {err.lineno} column {err.colno}"]) from None
    except (ValueError, RecursionError) as err:  # e.g. an integer with more digits than Python converts
        raise JSONProblems([f"(file): not acceptable JSON: {err}"]) from None
    count, bad = _count_and_scan(tree, max_values)
    if count > max_values:
        raise JSONProblems([f"(file): more than {max_values} JSON values; a submission has far fewer"])
    if bad or dups:
        problems: list[str] = []
        _walk(tree, "", dups, problems)
        raise JSONProblems(problems)
    return tree


def read_capped(path: str | Path, limit: int = MAX_BYTES) -> bytes:
    """Read at most ``limit`` bytes of the regular file ``path``; raise ``JSONProblems`` if it is larger
    (checked first by stat) or not a regular file (a FIFO or device would block or never end)."""
    import stat

    path = Path(path)
    fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)  # opening a FIFO does not wait for a writer
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            raise JSONProblems(["(file): not a regular file (a FIFO, device or folder); only regular files are read"])
        if info.st_size > limit:
            raise JSONProblems([f"(file): {info.st_size} bytes is over the {limit // 2**20} MiB limit (checked before parsing)"])
        with os.fdopen(fd, "rb", closefd=False) as f:
            data = f.read(limit + 1)
    finally:
        os.close(fd)
    if len(data) > limit:  # grew since stat
        raise JSONProblems([f"(file): more than {limit} bytes, over the {limit // 2**20} MiB limit"])
    return data


def load_path(path: str | Path) -> Any:
    """Read and parse a JSON file under the size, depth, number and key rules above."""
    return loads(read_capped(path))
