"""Packaging: every source package is installed under the corridor namespace, with its data."""

from __future__ import annotations

import ast
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FOLDERS = {"core": "corridor.core", "service": "corridor.service", "schemas": "corridor.schemas",
           "clients": "corridor.clients", "maps": "corridor.maps", "tools": "corridor.tools"}


def _config() -> dict:
    return tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]


def test_every_source_package_is_listed() -> None:
    config = _config()
    assert config["package-dir"] == {name: folder for folder, name in FOLDERS.items()}
    expected = set()
    for folder, name in FOLDERS.items():
        for init in (ROOT / folder).rglob("__init__.py"):
            rel = init.parent.relative_to(ROOT / folder)
            expected.add(".".join([name, *rel.parts]))
    assert expected == set(config["packages"])


def test_default_plant_files_are_package_data() -> None:
    patterns = _config()["package-data"]["corridor.maps"]
    for path in (ROOT / "maps").iterdir():
        if path.suffix in {".yaml", ".pgm", ".png", ".json"}:
            assert f"*{path.suffix}" in patterns, path.name


def _imports(folder: str) -> set[str]:
    found = set()
    for path in (ROOT / folder).rglob("*.py"):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                found.update(alias.name for alias in node.names)
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                found.add(node.module)
    return found


def test_imports_go_one_way() -> None:
    """clients -> schemas <- service -> core; core knows nothing of zenoh or the service."""
    core = _imports("core")
    assert not any(m.startswith(("zenoh", "corridor.service", "corridor.clients", "corridor.schemas.wire"))
                   for m in core)
    schemas = _imports("schemas")
    assert not any(m.startswith(("corridor.core", "corridor.service", "zenoh", "numba")) for m in schemas)
    clients = _imports("clients")
    assert not any(m.startswith(("corridor.core", "corridor.service", "numba")) for m in clients)


def test_tools_stay_outside_the_service() -> None:
    """core, schemas and clients never import corridor.tools; in the service only the CLI commands
    do; tools never import the service (benchmarks start it as a process)."""
    for folder in ("core", "schemas", "clients"):
        assert not any(m.startswith("corridor.tools") for m in _imports(folder)), folder
    assert not any(m.startswith("corridor.service") for m in _imports("tools"))
    for path in (ROOT / "service").rglob("*.py"):
        if path.parent.name == "commands":
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else []
            if isinstance(node, ast.ImportFrom) and node.module:
                names.append(node.module)
            assert not any(n.startswith("corridor.tools") for n in names), path
