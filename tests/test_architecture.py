"""The import graph: no circle between modules or between folders, and no import from a lower layer to a higher one.

The layer order is the one written in docs/architecture.md (the ```layers block, lowest first); this test reads
it from there, parses every module of ``h2r_bench/``, ``baselines/`` (``h2r_bench.baselines``) and ``envs/``
(``h2r_bench.envs``) with :mod:`ast` (nothing is imported), and names each offending import as ``file:line``.
Every import statement counts, also one inside a function (a lazy import is still a dependency); a string
entry point (``"module:Name"`` of a registry, loaded by ``importlib``) is not an import and is not followed.
"""

from __future__ import annotations

import ast
import re
from collections import defaultdict
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = {"h2r_bench": ROOT / "h2r_bench", "h2r_bench.baselines": ROOT / "baselines", "h2r_bench.envs": ROOT / "envs"}
FOLDER_PACKAGES = ("h2r_bench.baselines", "h2r_bench.envs")  # installed under h2r_bench, folders of their own


def _modules() -> dict[str, Path]:
    mods = {}
    for package, folder in PACKAGES.items():
        for path in sorted(folder.rglob("*.py")):
            parts = list(path.relative_to(folder).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            mods[".".join([package, *parts])] = path
    return mods


MODULES = _modules()


def unit(module: str) -> str:
    """The folder or top-level module that ``module`` belongs to: ``h2r_bench.metrics``, ``h2r_bench.runner``, ..."""
    for package in FOLDER_PACKAGES:
        if module == package or module.startswith(package + "."):
            return package
    return ".".join(module.split(".")[:2])


def _target(name: str) -> str | None:
    """The module of ours that ``import name`` loads (the longest known prefix), or None (not ours)."""
    while name and name not in MODULES:
        name = name.rpartition(".")[0]
    return name or None


def _imports(module: str, path: Path) -> list[tuple[str, int]]:
    """(imported module of ours, line) for every import statement in the file, at any depth."""
    tree = ast.parse(path.read_text(), str(path))
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package
                for _ in range(node.level - 1):
                    anchor = anchor.rpartition(".")[0]
                base = f"{anchor}.{base}" if base else anchor
            # `from pkg import mod` imports the submodule; `from mod import name` the module
            names = [f"{base}.{a.name}" if f"{base}.{a.name}" in MODULES else base for a in node.names]
        else:
            continue
        for name in names:
            target = _target(name)
            if target is not None and target != module:
                found.append((target, node.lineno))
    return found


EDGES = {m: _imports(m, p) for m, p in MODULES.items()}


def _where(module: str, line: int) -> str:
    return f"{MODULES[module].relative_to(ROOT)}:{line}"


def read_layers(text: str | None = None) -> list[list[str]]:
    """The ```layers block of docs/architecture.md: one layer a line, lowest first, units by their import name."""
    text = text if text is not None else (ROOT / "docs" / "architecture.md").read_text()
    block = re.search(r"```layers\n(.*?)```", text, re.S)
    assert block, "docs/architecture.md: no ```layers block"
    layers = []
    for line in block.group(1).splitlines():
        names = line.split("#")[0].split()
        if names:
            layers.append([n if n.startswith("h2r_bench") else f"h2r_bench.{n}" for n in names])
    return layers


LAYERS = read_layers()
RANK = {name: rank for rank, layer in enumerate(LAYERS) for name in layer}


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one node (Tarjan), each sorted."""
    index, low, on_stack, stack, out, counter = {}, {}, set(), [], [], [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                out.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def _describe(component: list[str], key) -> list[str]:
    """The imports that tie a circle together, as ``file:line -> module``."""
    members = set(component)
    lines = [f"{_where(m, line)} imports {t}" for m in sorted(MODULES) for t, line in EDGES[m]
             if key(m) in members and key(t) in members and key(m) != key(t)]
    return list(dict.fromkeys(lines))


def test_every_unit_has_a_layer():
    units = {unit(m) for m in MODULES}
    missing = sorted(units - set(RANK))
    assert not missing, f"not in the ```layers block of docs/architecture.md: {', '.join(missing)}; add each to its layer"
    stale = sorted(set(RANK) - units)
    assert not stale, f"docs/architecture.md names layers that are not in the code: {', '.join(stale)}"
    twice = sorted(n for n in RANK if sum(n in layer for layer in LAYERS) > 1)
    assert not twice, f"docs/architecture.md names these in more than one layer: {', '.join(twice)}"


def test_no_circle_between_modules():
    graph = {m: {t for t, _ in EDGES[m]} for m in MODULES}
    circles = _cycles(graph)
    assert not circles, "circles between modules:\n" + "\n".join(
        " <-> ".join(c) + "\n    " + "\n    ".join(_describe(c, lambda m: m)) for c in circles)


def test_no_circle_between_folders():
    graph = defaultdict(set)
    for m, targets in EDGES.items():
        graph[unit(m)] |= {unit(t) for t, _ in targets if unit(t) != unit(m)}
    circles = _cycles(graph)
    assert not circles, "circles between folders / top-level modules:\n" + "\n".join(
        " <-> ".join(c) + "\n    " + "\n    ".join(_describe(c, unit)) for c in circles)


def test_every_import_points_down():
    """An import may only name a unit of a lower layer (or its own unit); siblings of one layer do not import each other."""
    wrong = []
    for m in sorted(MODULES):
        for t, line in EDGES[m]:
            a, b = unit(m), unit(t)
            if a != b and a in RANK and b in RANK and RANK[b] >= RANK[a]:
                how = "a sibling of the same layer" if RANK[b] == RANK[a] else f"layer {RANK[b]}, above"
                wrong.append(f"{_where(m, line)} imports {t}: {b} is {how} {a} (layer {RANK[a]})")
    assert not wrong, "imports that do not point down (docs/architecture.md has the layer order):\n" + "\n".join(wrong)


@pytest.mark.parametrize("source, expected", [
    ("from h2r_bench.dataset import layout\n", "h2r_bench.dataset.layout"),
    ("from .layout import INFO_PATH\n", "h2r_bench.dataset.layout"),
    ("import h2r_bench.video\n", "h2r_bench.video"),
    ("def f():\n    from h2r_bench.splits import resolve_split\n", "h2r_bench.splits"),
    ("from h2r_bench.envs.scene import ROBOT_BASE\n", "h2r_bench.envs.scene"),
])
def test_the_parser_sees_each_form_of_import(tmp_path, source, expected):
    path = tmp_path / "__init__.py"
    path.write_text(source)
    assert [t for t, _ in _imports("h2r_bench.dataset", path)] == [expected]


def test_a_back_arrow_is_named_with_its_file_and_line(monkeypatch):
    """The check itself: an invented import from the dataset layer up to the runner is reported as file:line."""
    fake = dict(EDGES)
    fake["h2r_bench.dataset.layout"] = [*EDGES["h2r_bench.dataset.layout"], ("h2r_bench.runner", 7)]
    monkeypatch.setitem(globals(), "EDGES", fake)
    with pytest.raises(AssertionError, match=r"h2r_bench/dataset/layout.py:7 imports h2r_bench.runner"):
        test_every_import_points_down()
    with pytest.raises(AssertionError, match=r"h2r_bench.dataset <-> .*h2r_bench.runner"):
        test_no_circle_between_folders()


ENTRY_POINT = re.compile(r"^h2r_bench(\.\w+)+:\w+$")


def _entry_points() -> list[tuple[str, int, str]]:
    """(module, line, "module:Name") for every string constant of the package shaped like an entry point."""
    found = []
    for m, path in MODULES.items():
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Constant) and isinstance(node.value, str) and ENTRY_POINT.match(node.value):
                found.append((m, node.lineno, node.value))
    return found


def _defines(module: str, name: str) -> bool:
    tree = ast.parse(MODULES[module].read_text())
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)) and node.name == name:
            return True
        targets = node.targets if isinstance(node, ast.Assign) else [node.target] if isinstance(node, ast.AnnAssign) else []
        if any(isinstance(t, ast.Name) and t.id == name for t in targets):
            return True
        if isinstance(node, (ast.Import, ast.ImportFrom)) and any((a.asname or a.name) == name for a in node.names):
            return True
    return False


def test_entry_points_exist_and_those_pointing_up_are_listed():
    """A string ``"module:Name"`` is how a registry names a provider above it; each must resolve, and each that
    points up must be in the "Entry points" table of docs/architecture.md (so no import hides in a string)."""
    import fnmatch

    text = (ROOT / "docs" / "architecture.md").read_text()
    table = text.split("## Entry points", 1)[1].split("\n## ", 1)[0]
    listed = [row.split("|")[2].strip().strip("`") for row in table.splitlines() if row.startswith("| `")]
    problems = []
    for m, line, entry in _entry_points():
        module, name = entry.split(":")
        if module not in MODULES or not _defines(module, name):
            problems.append(f"{_where(m, line)}: {entry!r} names no such module or name")
            continue
        a, b = unit(m), unit(module)
        if a != b and RANK.get(b, -1) >= RANK.get(a, -1) and not any(fnmatch.fnmatch(entry, p) for p in listed):
            problems.append(f"{_where(m, line)}: {entry!r} points up ({a} -> {b}) and is not listed in docs/architecture.md")
    assert not problems, "\n".join(problems)
    assert _entry_points(), "the scan found no entry point at all (the pattern is wrong)"
