"""No import cycle in edge/ or export/: the core sits below everything that uses it, so a fact lives in one module
and the others import it (a cycle is what forced facts to be copied).

The graph, read from the source with `ast` (nothing is imported):
- a node is a module of edge/ or export/; a package is its `__init__.py`, named as the package;
- every `import` and `from ... import` statement counts wherever it is: at module level, inside a function or a
  class, under `if TYPE_CHECKING:` or in a `try:`. An import put inside a function to dodge a cycle is still the
  cycle;
- relative imports are resolved against the importing module's package;
- `from P import a` is an edge to the module P.a when there is one, else to P;
- importing P.Q.m runs P's and P.Q's `__init__` first, so an edge to P.Q.m is also an edge to P.Q and to P, except
  to the importer's own ancestor packages: those are initialised before the importer runs, so an edge from a
  submodule to its own parent package (or any package above it) is dropped. A package's `__init__` importing its
  own submodule is an ordinary edge;
- a cycle is a strongly connected component of two or more modules.
"""

from __future__ import annotations

import ast
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("edge", "export")


@dataclass(frozen=True)
class Edge:
    source: str
    target: str
    line: int  # of the import statement in the source module


def module_files(root: Path, packages: tuple[str, ...] = PACKAGES) -> dict[str, Path]:
    """Dotted module name -> file, for every .py under the packages."""
    out = {}
    for pkg in packages:
        for f in sorted((root / pkg).rglob("*.py")):
            parts = f.relative_to(root).with_suffix("").parts
            out[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = f
    return out


def _ancestors(name: str) -> list[str]:
    parts = name.split(".")
    return [".".join(parts[:i]) for i in range(1, len(parts))]


def _imported(node: ast.Import | ast.ImportFrom, name: str, is_package: bool, modules: dict[str, Path]) -> list[str]:
    """The modules one import statement names, before ancestors are added."""
    if isinstance(node, ast.Import):
        return [a.name for a in node.names]
    base = node.module or ""
    if node.level:
        package = name.split(".") if is_package else name.split(".")[:-1]
        anchor = package[: len(package) - node.level + 1]
        base = ".".join(anchor + ([base] if base else []))
    return [f"{base}.{a.name}" if f"{base}.{a.name}" in modules else base for a in node.names]


def import_edges(modules: dict[str, Path]) -> list[Edge]:
    """Every edge between the modules, by the rules in this file's docstring."""
    edges = []
    for name, path in modules.items():
        tree = ast.parse(path.read_text(), filename=str(path))
        own = set(_ancestors(name))
        for node in ast.walk(tree):
            if not isinstance(node, (ast.Import, ast.ImportFrom)):
                continue
            for target in _imported(node, name, path.name == "__init__.py", modules):
                for t in [target, *_ancestors(target)]:
                    if t in modules and t != name and t not in own:
                        edges.append(Edge(name, t, node.lineno))
    return edges


def cycles(edges: list[Edge]) -> list[list[str]]:
    """The strongly connected components of two or more modules (Tarjan's, iterative), each sorted."""
    graph: dict[str, set[str]] = {}
    for e in edges:
        graph.setdefault(e.source, set()).add(e.target)
        graph.setdefault(e.target, set())
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found = []
    for root in sorted(graph):
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            v, children = work[-1]
            w = next(children, None)
            if w is not None:
                if w not in index:
                    index[w] = low[w] = len(index)
                    stack.append(w)
                    on_stack.add(w)
                    work.append((w, iter(sorted(graph[w]))))
                elif w in on_stack:
                    low[v] = min(low[v], index[w])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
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
    return found


def describe(component: list[str], edges: list[Edge], modules: dict[str, Path], root: Path) -> str:
    """One loop through the component, each step with the file and line of its import, e.g.
    'edge/a.py:3 imports edge.b; edge/b.py:9 imports edge.a'."""
    members = set(component)
    step = {}
    for e in edges:
        if e.source in members and e.target in members:
            step.setdefault(e.source, {}).setdefault(e.target, e.line)
    # breadth-first from the first member back to itself: the shortest loop through it
    start = component[0]
    paths = {t: [(start, t)] for t in step.get(start, {})}
    frontier = list(paths)
    while start not in paths:
        nxt = []
        for v in frontier:
            for w in step.get(v, {}):
                if w not in paths:
                    paths[w] = paths[v] + [(v, w)]
                    nxt.append(w)
        frontier = nxt
    loop = "; ".join(f"{modules[s].relative_to(root)}:{step[s][t]} imports {t}" for s, t in paths[start])
    return f"import cycle among {', '.join(component)}: {loop}"


def test_edge_and_export_have_no_import_cycle():
    modules = module_files(ROOT)
    edges = import_edges(modules)
    assert len(modules) > 100 and len(edges) > 300  # the walk found the tree, not an empty folder
    found = [describe(c, edges, modules, ROOT) for c in cycles(edges)]
    assert not found, "\n".join(found)


def _package(root: Path, files: dict[str, str]) -> dict[str, Path]:
    for rel, text in files.items():
        (root / rel).parent.mkdir(parents=True, exist_ok=True)
        (root / rel).write_text(text)
    return module_files(root, ("pkg",))


def test_a_cycle_through_a_function_level_relative_import_is_found_and_named(tmp_path):
    modules = _package(tmp_path, {
        "pkg/__init__.py": "",
        "pkg/low.py": "def f():\n    from .high import g  # dodging the cycle at import time\n",
        "pkg/high.py": "from pkg import low\n",
    })  # fmt: skip
    edges = import_edges(modules)
    assert cycles(edges) == [["pkg.high", "pkg.low"]]
    message = describe(["pkg.high", "pkg.low"], edges, modules, tmp_path)
    assert message == ("import cycle among pkg.high, pkg.low: pkg/high.py:1 imports pkg.low; "
                       "pkg/low.py:2 imports pkg.high")


def test_a_submodule_importing_its_own_package_is_no_cycle_but_an_import_through_a_package_init_is(tmp_path):
    modules = _package(tmp_path, {
        "pkg/__init__.py": "",
        "pkg/core.py": "from pkg.sub import tools\n",  # runs pkg/sub/__init__.py, which imports pkg.sub.heavy
        "pkg/sub/__init__.py": "from pkg.sub.heavy import make\n",
        "pkg/sub/tools.py": "from pkg.sub import make\n",  # its own parent package: dropped
        "pkg/sub/heavy.py": "import pkg.core\nfrom . import tools\n",
    })  # fmt: skip
    edges = import_edges(modules)
    assert ("pkg.sub.tools", "pkg.sub") not in {(e.source, e.target) for e in edges}
    assert cycles(edges) == [["pkg.core", "pkg.sub", "pkg.sub.heavy"]]

