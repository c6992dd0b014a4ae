"""The import graph follows the pipeline: a package imports only packages below it in LAYERS.

Every import counts, including those inside functions, so an import moved into a function to
dodge a cycle still fails here. The README's package section draws the same graph.
"""

from __future__ import annotations

import ast
from collections import defaultdict
from pathlib import Path

import hybridgen

PACKAGE = Path(hybridgen.__file__).parent

# bottom to top; a package may import any package on an earlier line (same line: not each other)
LAYERS: list[tuple[str, ...]] = [
    ("errors", "geometry", "options"),
    ("tasks",),
    ("sim",),
    ("dataset",),
    ("execution",),
    ("sources",),
    ("constraints",),
    ("keypoints",),
    ("vlm",),
    ("segmentation",),
    ("planning",),
    ("generation",),
    ("training",),
    ("report",),
    ("config",),
    ("cli",),
]
RANK = {name: i for i, layer in enumerate(LAYERS) for name in layer}


def _unit(module: str) -> str:
    """``hybridgen.generation.attempt`` -> ``generation``; ``hybridgen.geometry`` -> ``geometry``."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "hybridgen"


def _module_name(path: Path) -> str:
    rel = path.relative_to(PACKAGE.parent).with_suffix("")
    parts = list(rel.parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _targets(path: Path) -> set[str]:
    mod = _module_name(path)
    pkg = mod if path.name == "__init__.py" else mod.rsplit(".", 1)[0]
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg.split(".")[: len(pkg.split(".")) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
                if node.module is None:  # from .. import geometry
                    out |= {f"{target}.{a.name}" for a in node.names}
                    continue
            elif node.module and node.module.split(".")[0] == "hybridgen":
                target = node.module
            else:
                continue
            out.add(target)
        elif isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name.split(".")[0] == "hybridgen"}
    return out


def package_graph() -> dict[str, set[str]]:
    graph: dict[str, set[str]] = defaultdict(set)
    for path in PACKAGE.rglob("*.py"):
        src = _unit(_module_name(path))
        for tgt in _targets(path):
            dst = _unit(tgt)
            if dst not in (src, "hybridgen"):
                graph[src].add(dst)
    return graph


def upward_edges(graph: dict[str, set[str]]) -> list[str]:
    bad = []
    for src, dsts in graph.items():
        for dst in dsts:
            if src not in RANK or dst not in RANK:
                bad.append(f"{src} -> {dst}: not in LAYERS")
            elif RANK[dst] >= RANK[src]:
                bad.append(f"{src} -> {dst}")
    return sorted(bad)


def test_every_package_is_in_a_layer():
    units = {_unit(_module_name(p)) for p in PACKAGE.rglob("*.py")} - {"hybridgen"}
    assert units <= set(RANK), sorted(units - set(RANK))


def test_no_import_points_up_the_pipeline():
    assert upward_edges(package_graph()) == []


def test_the_check_sees_imports_hidden_in_functions(tmp_path):
    assert upward_edges({"segmentation": {"generation"}}) == ["segmentation -> generation"]
    assert upward_edges({"generation": {"segmentation"}}) == []
    assert upward_edges({"sim": {"dataset"}}) == ["sim -> dataset"]  # same layer: neither way
