"""No two modules of vislog import each other, directly or around a longer circle.

The graph is grimp's (the one import-linter checks the layers on): every import statement in
every module, at module level or inside a function, under ``TYPE_CHECKING`` or not. A cycle is a
strongly connected component of more than one module (Tarjan's algorithm), so a circle of any
length is found. A package's ``__init__`` counts as a module like any other; importing a
submodule does not, by itself, make an edge to its package.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

_FIND_CYCLES = r"""
import json, sys
import grimp

graph = grimp.build_graph("vislog", cache_dir=None)
adj = {m: sorted(graph.find_modules_directly_imported_by(m)) for m in sorted(graph.modules)}
index, low, stack, on_stack, cycles = {}, {}, [], set(), []

def visit(root):
    # Tarjan's strongly connected components, iteratively (no recursion limit on deep chains).
    work = [(root, iter(adj[root]))]
    index[root] = low[root] = len(index)
    stack.append(root); on_stack.add(root)
    while work:
        node, children = work[-1]
        for child in children:
            if child not in index:
                index[child] = low[child] = len(index)
                stack.append(child); on_stack.add(child)
                work.append((child, iter(adj[child])))
                break
            if child in on_stack:
                low[node] = min(low[node], index[child])
        else:
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                comp = []
                while True:
                    top = stack.pop(); on_stack.discard(top); comp.append(top)
                    if top == node:
                        break
                if len(comp) > 1:
                    edges = [f"{a} -> {b}" for a in sorted(comp) for b in adj[a] if b in comp]
                    cycles.append({"modules": sorted(comp), "edges": edges})

for module in adj:
    if module not in index:
        visit(module)
json.dump(cycles, sys.stdout)
"""


def _cycles(root: Path) -> list[dict[str, list[str]]]:
    res = subprocess.run(
        [sys.executable, "-c", _FIND_CYCLES],
        capture_output=True,
        text=True,
        cwd=root,
        env={"PYTHONPATH": str(root), "PATH": "/usr/bin:/bin"},
        check=True,
    )
    return json.loads(res.stdout)


def test_no_module_imports_itself_around_a_circle() -> None:
    cycles = _cycles(ROOT)
    assert cycles == [], "import cycles:\n" + "\n".join(
        "  " + " | ".join(c["edges"]) for c in cycles
    )


def test_the_check_finds_a_direct_and_a_longer_circle(tmp_path: Path) -> None:
    shutil.copytree(
        ROOT / "vislog", tmp_path / "vislog", ignore=shutil.ignore_patterns("__pycache__")
    )
    assert _cycles(tmp_path) == []  # the copy is clean
    geo = tmp_path / "vislog" / "geometry"
    # a direct pair, the import deferred into a function (still an edge)
    (geo / "_a.py").write_text("def f():\n    from vislog.geometry import _b  # noqa\n")
    (geo / "_b.py").write_text("from vislog.geometry import _a  # noqa\n")
    # a circle of three, one edge behind TYPE_CHECKING (still an edge)
    (geo / "_c.py").write_text("from vislog.geometry import _d  # noqa\n")
    (geo / "_d.py").write_text("from vislog.geometry import _e  # noqa\n")
    (geo / "_e.py").write_text(
        "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from vislog.geometry import _c  # noqa\n"
    )
    found = sorted(tuple(c["modules"]) for c in _cycles(tmp_path))
    assert found == [
        ("vislog.geometry._a", "vislog.geometry._b"),
        ("vislog.geometry._c", "vislog.geometry._d", "vislog.geometry._e"),
    ]
