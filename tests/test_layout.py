"""The layout shows the data flow: the layering contract holds (import-linter) and no module
imports another that imports it back, directly or through others."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from tests.conftest import ROOT


def _cycles() -> list[list[str]]:
    """The import cycles among the suite's modules (strongly connected components of two or more)."""
    import grimp

    graph = grimp.build_graph("bench", "methods", "systems")
    modules = sorted(graph.modules)
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []
    sys.setrecursionlimit(max(sys.getrecursionlimit(), 10_000))

    def visit(m: str) -> None:
        index[m] = low[m] = len(index)
        stack.append(m)
        on_stack.add(m)
        for n in graph.find_modules_directly_imported_by(m):
            if n not in index:
                visit(n)
                low[m] = min(low[m], low[n])
            elif n in on_stack:
                low[m] = min(low[m], index[n])
        if low[m] == index[m]:
            component = []
            while True:
                n = stack.pop()
                on_stack.discard(n)
                component.append(n)
                if n == m:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for m in modules:
        if m not in index:
            visit(m)
    return found


def test_no_import_cycle() -> None:
    assert _cycles() == []


def test_the_layering_contract_holds() -> None:
    import shutil

    beside = Path(sys.executable).parent / "lint-imports"  # this interpreter's (a virtual environment not activated)
    out = subprocess.run([str(beside) if beside.is_file() else shutil.which("lint-imports") or "lint-imports"],
                         cwd=ROOT, capture_output=True,
                         text=True, timeout=300)
    assert out.returncode == 0 and "3 kept, 0 broken" in out.stdout, out.stdout[-3000:] + out.stderr[-2000:]
