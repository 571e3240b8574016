"""The product apart from its rig: edge never imports export (torch's work runs in export's own processes), and
nothing an edge box runs imports the rig (only the CLI's rig commands do, when called)."""

from __future__ import annotations

import ast
from pathlib import Path

EDGE = Path(__file__).resolve().parents[3] / "edge"


def _imports(path: Path) -> set[str]:
    """Every module a file imports, at its top or inside a function."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            found |= {node.module} | {f"{node.module}.{a.name}" for a in node.names}
    return found


def _importers(prefix: str, files) -> list[str]:
    return sorted(f"{p.relative_to(EDGE.parent)} imports {m}" for p in files for m in _imports(p)
                  if m == prefix or m.startswith(prefix + "."))


def test_edge_never_imports_export():
    assert _importers("export", EDGE.rglob("*.py")) == []


def test_the_product_never_imports_the_rig():
    product = [p for p in EDGE.rglob("*.py") if p.relative_to(EDGE).parts[0] not in ("rig", "cli")]
    assert len(product) > 50 and _importers("edge.rig", product) == []
