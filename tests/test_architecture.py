"""Import structure of corridor.core: no import cycle, counting every import statement
(module level, inside functions, under TYPE_CHECKING; relative and absolute)."""

from __future__ import annotations

import ast
from pathlib import Path

import networkx as nx

CORE = Path(__file__).resolve().parents[1] / "core"
PREFIX = "corridor.core"


def core_modules() -> dict[str, Path]:
    """Module name -> file for every module of corridor.core (packages by their __init__)."""
    out = {}
    for path in sorted(CORE.rglob("*.py")):
        parts = list(path.relative_to(CORE).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join([PREFIX, *parts])] = path
    return out


def _resolve(name: str, modules: dict[str, Path]) -> str | None:
    """The longest corridor.core module that ``name`` (a module or module.attribute) names."""
    while name.startswith(PREFIX):
        if name in modules:
            return name
        name = name.rpartition(".")[0]
    return None


def import_graph() -> nx.DiGraph:
    """Directed graph: module -> every corridor.core module it imports anywhere in its body."""
    modules = core_modules()
    graph = nx.DiGraph()
    graph.add_nodes_from(modules)
    for mod, path in modules.items():
        package = mod if path.name == "__init__.py" else mod.rpartition(".")[0]
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            targets: list[str] = []
            if isinstance(node, ast.Import):
                targets = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = package.split(".")
                    base = base[: len(base) - (node.level - 1)]
                    origin = ".".join(base + ([node.module] if node.module else []))
                else:
                    origin = node.module or ""
                targets = [f"{origin}.{alias.name}" for alias in node.names] + [origin]
            for target in targets:
                found = _resolve(target, modules)
                if found is not None and found != mod:
                    graph.add_edge(mod, found)
    return graph


def test_the_import_graph_sees_the_kinds_of_imports() -> None:
    graph = import_graph()
    assert graph.number_of_nodes() >= 15
    assert graph.has_edge("corridor.core.planners", "corridor.core.plant")  # relative "from .plant import"
    assert graph.has_edge("corridor.core.hybrid_astar", "corridor.core.collision")
    assert graph.has_edge("corridor.core.search.kernel", "corridor.core.collision")  # from a subpackage


def test_corridor_core_has_no_import_cycle() -> None:
    cycles = sorted(sorted(c) for c in nx.simple_cycles(import_graph()))
    assert cycles == [], f"import cycles in corridor.core: {cycles}"
