"""The prepared-leg snapshot file (``corridor.service.leg_snapshot``) as bytes on disk: where it
lives, its format tag, reading and writing its gzip-compressed JSON. Standard library only, so a
cold ``serve`` can tell whether its plants have snapshots before numba is imported."""

from __future__ import annotations

import gzip
import json
from pathlib import Path
from typing import Any

FORMAT = "corridor-prepared-legs/1"
SUFFIX = ".legs.json.gz"


def snapshot_path(plant_path: str | Path) -> Path:
    """Where the snapshot of the plant file ``plant_path`` lives: beside it, ``<stem>.legs.json.gz``."""
    path = Path(plant_path)
    return path.with_name(path.stem + SUFFIX)


def package_version() -> str:
    """The installed corridor version (``unknown`` outside an installed package)."""
    from importlib import metadata

    try:
        return metadata.version("corridor")
    except metadata.PackageNotFoundError:
        return "unknown"


def read_document(path: str | Path) -> Any:
    """The decoded document at ``path``; OSError (missing, not gzip), EOFError or ValueError (not JSON)."""
    return json.loads(gzip.decompress(Path(path).read_bytes()).decode("utf-8"))


def write_document(document: dict, path: str | Path) -> None:
    """Write ``document`` compressed (one leg per line inside; mtime 0: the same legs, the same bytes)."""
    text = json.dumps(document, separators=(",", ":"), allow_nan=False).replace('{"from"', '\n{"from"') + "\n"
    Path(path).write_bytes(gzip.compress(text.encode("utf-8"), 9, mtime=0))


def written_here(plant_path: str | Path) -> bool:
    """True when the plant file has a snapshot beside it with legs, written by this corridor
    version (its plant version is checked when it is loaded with the plant)."""
    try:
        document = read_document(snapshot_path(plant_path))
    except (OSError, EOFError, ValueError):
        return False
    if not isinstance(document, dict) or document.get("format") != FORMAT:
        return False
    profiles = document.get("profiles")
    if not isinstance(profiles, dict) or not any(isinstance(p, dict) and p.get("legs") for p in profiles.values()):
        return False
    return document.get("corridor_version") == package_version()
