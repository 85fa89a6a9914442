"""No import circles in the package, hidden or not.

The graph is read from the source with ``ast``: every ``import`` and ``from ... import`` of every module of
``mobman_mj`` (the laws' folder, installed as ``mobman_mj.controllers``, included), at module level and inside
functions alike (an import moved into a function to break a circle hides it; it does not remove it). An edge
goes from a module to each module of the package it imports: ``from a.b import c`` to ``a.b.c`` where that is a
module, else to ``a.b``; and to every package between (``a.b``'s ``__init__`` runs first) that does not hold the
importer. ``if TYPE_CHECKING:`` blocks are left out: they never run. A circle is a strongly connected component
of more than one module (or a module importing itself); the test prints one cycle through each.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import mobman_mj
import mobman_mj.controllers

PACKAGE = "mobman_mj"


def _module_files() -> dict[str, Path]:
    """Every module of the package by dotted name (``mobman_mj.controllers`` from its own folder)."""
    roots = {
        PACKAGE: Path(mobman_mj.__file__).parent,
        f"{PACKAGE}.controllers": Path(mobman_mj.controllers.__file__).parent,
    }
    out: dict[str, Path] = {}
    for prefix, root in roots.items():
        for p in sorted(root.rglob("*.py")):
            rel = p.relative_to(root).with_suffix("")
            parts = [x for x in rel.parts if x != "__init__"]
            name = ".".join([prefix, *parts])
            out.setdefault(name, p)
    return out


def _is_package(name: str, files: dict[str, Path]) -> bool:
    return files[name].name == "__init__.py"


def _type_checking_only(node: ast.AST) -> bool:
    test = getattr(node, "test", None)
    return isinstance(node, ast.If) and (
        (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING")
        or (isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")
    )


def _imports(tree: ast.AST):
    """Every import node of ``tree`` but those under ``if TYPE_CHECKING:``."""
    stack = [tree]
    while stack:
        node = stack.pop()
        if _type_checking_only(node):
            stack.extend(node.orelse)
            continue
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            yield node
        stack.extend(ast.iter_child_nodes(node))


def import_graph() -> dict[str, set[str]]:
    """module -> the package's modules it imports (see the module docstring)."""
    files = _module_files()
    graph: dict[str, set[str]] = {m: set() for m in files}
    for mod, path in files.items():
        here = mod if _is_package(mod, files) else mod.rpartition(".")[0]
        targets: list[str] = []
        for node in _imports(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                targets += [a.name for a in node.names]
                continue
            base = node.module or ""
            if node.level:
                up = here.split(".")[: len(here.split(".")) - (node.level - 1)]
                base = ".".join([*up, base] if base else up)
            for a in node.names:
                sub = f"{base}.{a.name}"
                targets.append(sub if sub in files else base)
        for t in targets:
            if t not in files or t == mod:
                continue  # outside the package, or a package's __init__ naming itself
            parts = t.split(".")
            for i in range(2, len(parts)):  # the packages between run their __init__ first
                pkg = ".".join(parts[:i])
                if pkg in files and mod != pkg and not mod.startswith(pkg + "."):
                    graph[mod].add(pkg)
            graph[mod].add(t)
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """One cycle (a list of modules, the first repeated at the end) through each strongly connected component of
    ``graph`` that has one (Tarjan's algorithm, then a shortest cycle from the component's first module)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    comps: list[list[str]] = []

    def strong(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                strong(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            comps.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            strong(v)
    out = []
    for comp in comps:
        start = comp[0]
        if len(comp) == 1 and start not in graph[start]:
            continue
        inside = set(comp)
        prev: dict[str, str] = {}
        frontier = [start]
        found = None
        while frontier and found is None:  # breadth first: a shortest cycle back to start
            nxt = []
            for v in frontier:
                for w in sorted(graph[v] & inside):
                    if w == start:
                        found = v
                        break
                    if w not in prev:
                        prev[w] = v
                        nxt.append(w)
                if found is not None:
                    break
            frontier = nxt
        path = [start]
        v = found
        while v != start:
            path.append(v)
            v = prev[v]
        out.append([start, *reversed(path[1:]), start])
    return out


def test_graph_sees_function_level_imports():
    """The walker reads an import inside a function: the runner imports the figures' module only in functions."""
    assert "mobman_mj.figures" in import_graph()["mobman_mj.runner"]


def test_cycle_finder_finds_a_planted_cycle():
    g = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert cycles(g) == [["a", "b", "c", "a"]]


#: circles known and left for now, each with why; its test fails (strict xfail) once the circle is gone, so that
#: the entry is removed then
KNOWN_CYCLES = {
    ("mobman_mj.loop", "mobman_mj.stepper"): (
        "loop.run drives stepper.ClosedLoop (imported inside run), and stepper is built on loop's row layout, "
        "Trajectory and Disturbance: run belongs in stepper, which needs its importers (runner.py among them) "
        "changed with the one-wing move"
    ),
}


def _reachable(graph: dict[str, set[str]], start: str) -> set[str]:
    seen, stack = {start}, [start]
    while stack:
        for w in graph[stack.pop()]:
            if w not in seen:
                seen.add(w)
                stack.append(w)
    return seen


def _component(graph: dict[str, set[str]], module: str) -> frozenset[str]:
    """The strongly connected component of ``module``: what it reaches and what reaches it back."""
    return frozenset(m for m in _reachable(graph, module) if module in _reachable(graph, m))


def test_no_import_cycles_but_the_known():
    """Every circle is one of ``KNOWN_CYCLES`` (its modules, no more): a new one fails here, printed."""
    graph = import_graph()
    known = {frozenset(k) for k in KNOWN_CYCLES}
    new = [c for c in cycles(graph) if _component(graph, c[0]) not in known]
    assert not new, "import cycles:\n" + "\n".join(" -> ".join(c) for c in new)


@pytest.mark.parametrize(
    "modules",
    [
        pytest.param(k, marks=pytest.mark.xfail(strict=True, reason=why), id="-".join(k))
        for k, why in KNOWN_CYCLES.items()
    ],
)
def test_known_cycle_is_gone(modules):
    """A known circle, until it is broken (then this passes, which fails the strict xfail: remove the entry)."""
    graph = import_graph()
    a, b = modules
    assert b not in _component(graph, a), f"{a} and {b} import each other"
