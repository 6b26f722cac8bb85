"""Writing a draft: the plant document as YAML or JSON, validated in a temporary file beside the
output and moved into place only when ``corridor validate`` would accept it."""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from ..errors import InputError, PlantError
from ..grid_map import load_ros_map
from ..plant import validate_plant_file
from ..vehicle import Vehicle
from .draft import DraftResult, draft_plant
from .stations import StationSpec


def dump_document(doc: dict, path: Path) -> None:
    """Write a plant document as JSON (``.json``) or YAML (libyaml's dumper when available)."""
    if path.suffix.lower() == ".json":
        path.write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")
        return
    dumper = getattr(yaml, "CSafeDumper", yaml.SafeDumper)
    header = "# drafted by corridor plant draft (docs/draft.md); check it before use\n"
    path.write_text(header + yaml.dump(doc, Dumper=dumper, sort_keys=False, default_flow_style=None), "utf-8")


def draft_to_file(
    map_yaml: str,
    footprint: Any,
    turning_radius: float,
    output: str,
    stations: Sequence[StationSpec] = (),
    name: str | None = None,
) -> tuple[DraftResult, Any]:
    """Draft, validate and write ``output``; returns (DraftResult, ValidationReport). Raises
    PlantError (nothing written) when the draft does not validate."""
    map_path = Path(map_yaml).resolve()
    out = Path(output)
    out_dir = out.resolve().parent
    if not out_dir.is_dir():
        raise InputError("output", output, "its folder does not exist")
    grid = load_ros_map(map_path)
    vehicle = Vehicle(_footprint(footprint), turning_radius, True, 0.0, "vehicle")
    ref = os.path.relpath(map_path, out_dir)
    result = draft_plant(grid, vehicle, stations, map_ref=ref, name=name or out.stem)
    fd, tmp = tempfile.mkstemp(prefix=".draft-", suffix=out.suffix or ".yaml", dir=out_dir)
    os.close(fd)
    tmp_path = Path(tmp)
    os.chmod(tmp_path, _file_mode(out))  # mkstemp makes it 0600: a plant file others must read
    try:
        dump_document(result.document, tmp_path)
        report = validate_plant_file(tmp_path)
        if not report.ok:
            raise PlantError(
                "output", output, f"the draft does not validate ({len(report.errors)} problem(s)): {report.errors[0]}",
                report.errors,
            )
        os.replace(tmp_path, out)
    finally:
        if tmp_path.exists():
            tmp_path.unlink()
    report.path = str(out)
    return result, report


def _file_mode(path: Path) -> int:
    """The mode a new file gets here (0666 less the umask), or that of the file it replaces."""
    if path.exists():
        return path.stat().st_mode & 0o777
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


def _footprint(value: Any) -> np.ndarray:
    """A footprint as an (N, 2) float array; InputError unless it is a list of [x, y] finite numbers."""
    ok = isinstance(value, (list, tuple)) and all(
        isinstance(p, (list, tuple))
        and len(p) == 2
        and all(isinstance(v, (int, float)) and not isinstance(v, bool) and np.isfinite(v) for v in p)
        for p in value
    )
    if not ok:
        raise InputError("footprint", value, "must be a list of [x, y] points (finite numbers, m)")
    return np.array(value, dtype=float).reshape(-1, 2)

