"""The bounded JSON reader: depth, size, duplicate keys and non-finite numbers, each named by path."""

from __future__ import annotations

import json

import pytest

from h2r_bench import safejson


def test_plain_json_parses_to_plain_types():
    tree = safejson.loads(b'{"a": [1, 2.5, "x", null, true], "b": {"c": -0.0}}')
    assert tree == {"a": [1, 2.5, "x", None, True], "b": {"c": -0.0}}
    assert type(tree) is dict and type(tree["b"]) is dict


@pytest.mark.parametrize(
    "text, depth",
    [(b"1", 0), (b"[]", 1), (b'{"a": [[{}]]}', 4), (b'["[[[[", "\\"[[[", {"k]": "}}}"}]', 2)],
)
def test_depth_ignores_brackets_in_strings(text, depth):
    assert safejson.max_depth(text) == depth


def test_deep_text_is_refused_before_json_sees_it(monkeypatch):
    monkeypatch.setattr(json, "loads", lambda *a, **k: pytest.fail("json.loads reached"))
    with pytest.raises(safejson.JSONProblems, match="nested 1000000 levels"):
        safejson.loads(b"[" * 1_000_000 + b"]" * 1_000_000)


def test_problems_name_the_path():
    text = b'{"a": {"b": 1, "b": 2}, "c": [0, NaN, {"d": -Infinity, "e": 1e400}]}'
    with pytest.raises(safejson.JSONProblems) as info:
        safejson.loads(text)
    assert info.value.problems == [
        "a.b: duplicate key 'b' in one JSON object (keep exactly one)",
        "c[1]: NaN is not a finite number (NaN and Infinity are not allowed; a metric that could not be "
        "computed has value null and a reason)",
        "c[2].d: -Infinity is not a finite number (NaN and Infinity are not allowed; a metric that could not be "
        "computed has value null and a reason)",
        "c[2].e: a number too large for a 64-bit float (read as inf) is not a finite number (NaN and Infinity "
        "are not allowed; a metric that could not be "
        "computed has value null and a reason)",
    ]


def test_size_limit_is_checked_by_stat(tmp_path):
    path = tmp_path / "big.json"
    path.write_bytes(b"[" + b"0," * 20 + b"0]")
    assert safejson.read_capped(path, limit=100) == path.read_bytes()
    with pytest.raises(safejson.JSONProblems, match="over the"):
        safejson.read_capped(path, limit=10)


def test_huge_integer_is_a_problem_not_a_crash():
    with pytest.raises(safejson.JSONProblems, match="not acceptable JSON"):
        safejson.loads(b"[" + b"9" * 5000 + b"]")


def test_too_many_values_are_refused_before_the_schema():
    with pytest.raises(safejson.JSONProblems, match="more than 10 JSON values"):
        safejson.loads(b"[" + b"0," * 20 + b"0]", max_values=10)
