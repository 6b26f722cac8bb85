"""Packaging: every source package is installed under the corridor namespace, with its data."""

from __future__ import annotations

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
