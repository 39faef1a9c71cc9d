"""The import graph: no cycles anywhere, not even through function-local imports.

import-linter's layer contracts (``make lint``) keep the arrows between apps one way;
this test checks what they cannot: that no two modules reach each other, inside an app
as well (``services`` ↔ ``tasks`` was such a pair, hidden in a function).
"""

from __future__ import annotations

import sys

import grimp

ROOTS = ("crowdplatform", "hits", "tilegame", "robots")


def _cycles(graph) -> list[list[str]]:
    modules = [m for m in graph.modules if ".migrations" not in m]
    known = set(modules)
    edges = {
        m: [n for n in graph.find_modules_directly_imported_by(m) if n in known] for m in modules
    }
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []
    counter = [0]

    def visit(v: str) -> None:  # Tarjan's strongly connected components
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on_stack.add(v)
        for w in edges[v]:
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
                found.append(sorted(component))

    limit = sys.getrecursionlimit()
    sys.setrecursionlimit(max(limit, 10_000))
    try:
        for m in modules:
            if m not in index:
                visit(m)
    finally:
        sys.setrecursionlimit(limit)
    return found


def test_no_module_imports_reach_back_to_themselves():
    graph = grimp.build_graph(*ROOTS)
    assert _cycles(graph) == []


def test_the_cycle_finder_finds_a_planted_cycle():
    graph = grimp.ImportGraph()
    for name in ("crowdplatform.a", "crowdplatform.b", "crowdplatform.c"):
        graph.add_module(name)
    graph.add_import(importer="crowdplatform.a", imported="crowdplatform.b")
    graph.add_import(importer="crowdplatform.b", imported="crowdplatform.a")
    graph.add_import(importer="crowdplatform.b", imported="crowdplatform.c")
    assert _cycles(graph) == [["crowdplatform.a", "crowdplatform.b"]]
