"""``corridor plant draft MAP_YAML --footprint '[[x, y], ...]' --turning-radius R [--stations FILE]
--output PLANT.yaml [--plot FILE.png]``: a plant drafted from a map (docs/draft.md).

The draft is written to a temporary file beside ``--output``, validated as ``corridor validate``
does, and moved into place only when it is valid; otherwise the problems are listed and nothing
is written (exit status 2)."""

from __future__ import annotations

import argparse
import json
import os
import tempfile
from pathlib import Path
from typing import Any

import yaml


def read_stations(path: str) -> list[Any]:
    """The ``--stations`` file (YAML or JSON): ``stations: [{id, pose: [x, y, theta], reverse, name,
    approach}]`` or a bare list of those; InputError naming the entry and field."""
    from corridor.core.draft import StationSpec
    from corridor.core.errors import InputError

    try:
        data = yaml.safe_load(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError("stations", path, "file not found") from None
    except yaml.YAMLError as exc:
        raise InputError("stations", path, f"not valid YAML/JSON: {exc}".replace("\n", " ")) from None
    items = data.get("stations") if isinstance(data, dict) else data
    if not isinstance(items, list):
        raise InputError("stations", path, "must hold a list 'stations: [{id, pose: [x, y, theta], reverse}]'")
    out, seen = [], set()
    for i, item in enumerate(items):
        where = f"stations[{i}]"
        if not isinstance(item, dict):
            raise InputError(where, item, "must be a mapping with id and pose")
        unknown = set(item) - {"id", "pose", "reverse", "name", "approach"}
        if unknown:
            raise InputError(f"{where}.{sorted(unknown)[0]}", item[sorted(unknown)[0]], "unknown field")
        sid = str(item.get("id", "")).strip()
        if not sid:
            raise InputError(f"{where}.id", item.get("id"), "is required")
        if sid in seen:
            raise InputError(f"{where}.id", sid, "duplicate station id")
        seen.add(sid)
        pose = item.get("pose")
        if (
            not isinstance(pose, list)
            or len(pose) != 3
            or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in pose)
            or not all(abs(float(v)) < float("inf") for v in pose)
        ):
            raise InputError(f"{where}(id={sid}).pose", pose, "must be [x, y, theta] (finite numbers, m and rad)")
        reverse = item.get("reverse", True)
        if not isinstance(reverse, bool):
            raise InputError(f"{where}(id={sid}).reverse", reverse, "must be true or false")
        approach = item.get("approach")
        if approach is not None and (
            not isinstance(approach, (int, float)) or isinstance(approach, bool) or not 0.3 <= approach <= 20
        ):
            raise InputError(f"{where}(id={sid}).approach", approach, "must be a length in [0.3, 20] m")
        out.append(StationSpec(sid, tuple(float(v) for v in pose), reverse, str(item.get("name", "")), approach))
    return out


def parse_footprint(text: str) -> Any:
    """``--footprint`` JSON ``[[x, y], ...]`` (vehicle frame, m)."""
    from corridor.core.errors import InputError

    try:
        value = json.loads(text)
    except json.JSONDecodeError:
        raise InputError("footprint", text, "must be JSON like [[-0.1,-0.2],[0.5,-0.2],[0.5,0.2],[-0.1,0.2]]") from None
    return value


def dump_document(doc: dict, path: Path) -> None:
    """Write a plant document as JSON (``.json``) or YAML (libyaml's dumper when available)."""
    if path.suffix.lower() == ".json":
        path.write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")
        return
    dumper = getattr(yaml, "CSafeDumper", yaml.SafeDumper)
    header = "# drafted by corridor plant draft (docs/draft.md); check it before use\n"
    path.write_text(header + yaml.dump(doc, Dumper=dumper, sort_keys=False, default_flow_style=None), "utf-8")


def draft_to_file(
    map_yaml: str, footprint: Any, turning_radius: float, output: str, stations: list[Any] = (), name: str | None = None
) -> tuple[Any, Any]:
    """Draft, validate and write ``output``; returns (DraftResult, ValidationReport). Raises
    PlantError (nothing written) when the draft does not validate."""
    import numpy as np

    from corridor.core.draft import draft_plant
    from corridor.core.errors import PlantError
    from corridor.core.grid_map import load_ros_map
    from corridor.core.plant import validate_plant_file
    from corridor.core.vehicle import Vehicle

    map_path = Path(map_yaml).resolve()
    out = Path(output)
    out_dir = out.resolve().parent
    if not out_dir.is_dir():
        from corridor.core.errors import InputError

        raise InputError("output", output, "its folder does not exist")
    grid = load_ros_map(map_path)
    vehicle = Vehicle(np.asarray(footprint, dtype=float), turning_radius, True, 0.0, "vehicle")
    ref = os.path.relpath(map_path, out_dir)
    result = draft_plant(grid, vehicle, stations, map_ref=ref, name=name or out.stem)
    fd, tmp = tempfile.mkstemp(prefix=".draft-", suffix=out.suffix or ".yaml", dir=out_dir)
    os.close(fd)
    tmp_path = Path(tmp)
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


def run_draft(args: argparse.Namespace) -> int:
    from corridor.core.errors import InputError

    if args.turning_radius is None or not args.turning_radius > 0:
        raise InputError("turning_radius", args.turning_radius, "must be > 0 (m)")
    stations = read_stations(args.stations) if args.stations else []
    result, report = draft_to_file(args.map, parse_footprint(args.footprint), args.turning_radius, args.output,
                                   stations, args.name)
    s = result.summary
    print(
        f"{args.output}: drafted in {result.timings['total']:.2f} s and valid: {s['passages']} corridors, "
        f"{s['junctions']} junctions, {s['machine_areas']} machine areas, {s['lanes']} lanes "
        f"({s['segments']} segments), {s['stations']} stations"
    )
    for note in result.notes:
        print(f"note: {note}")
    if args.plot:
        from corridor.core.plant import load_plant
        from corridor.tools.plotting import plot_plant

        plot_plant(load_plant(args.output), args.plot, title=f"draft of {Path(args.map).name}")
        print(f"plot: {args.plot}")
    return 0


def add_draft_parser(actions: argparse._SubParsersAction) -> None:
    """Add ``plant draft`` to the ``plant`` subcommands."""
    p = actions.add_parser("draft", help="draft a plant (zones, lanes, stations) from a ROS map")
    p.add_argument("map", metavar="MAP_YAML", help="ROS map_server YAML")
    p.add_argument("--footprint", required=True, help="vehicle footprint '[[x, y], ...]' (m, vehicle frame)")
    p.add_argument("--turning-radius", type=float, required=True, help="minimum turning radius (m)")
    p.add_argument("--stations", default=None, metavar="FILE", help="stations file (docs/draft.md)")
    p.add_argument("--output", required=True, metavar="PLANT", help="plant file to write (.yaml or .json)")
    p.add_argument("--name", default=None, help="plant name (default: the output file's stem)")
    p.add_argument("--plot", default=None, metavar="PNG", help="also draw the drafted plant (extra 'plot')")
    p.set_defaults(func=run_draft)


