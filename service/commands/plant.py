"""``corridor plant show [PLANT] --json``: the resolved plant, so other tools can check paths."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any


def _r(v: float) -> float:
    return round(float(v), 6)


def plant_document(plant: Any) -> dict:
    """The resolved plant: absolute map path, grid, vehicle profiles, zones, nodes, segments, stations."""
    grid = plant.grid
    doc: dict[str, Any] = {
        "name": plant.name,
        "version": plant.version,
        "source": str(plant.path) if plant.path else "",
        "map": {
            "yaml": str(grid.source),
            "resolution": grid.resolution,
            "origin": [grid.origin_x, grid.origin_y, grid.origin_yaw],
            "rows": grid.rows,
            "cols": grid.cols,
            "width_m": grid.width_m,
            "height_m": grid.height_m,
        },
        "default_vehicle": plant.default_vehicle,
        "vehicles": [
            {
                "name": prof.name,
                "footprint": [[_r(x), _r(y)] for x, y in prof.vehicle.footprint],
                "collision_polygon": [[_r(x), _r(y)] for x, y in prof.vehicle.collision_polygon],
                "min_turning_radius": prof.vehicle.min_turning_radius,
                "allow_reverse": prof.vehicle.allow_reverse,
                "padding": prof.vehicle.padding,
                "heading_bins": prof.heading_bins,
            }
            for prof in plant.profiles.values()
        ],
        "zones": [
            {
                "id": z.id,
                "kind": z.kind,
                "name": z.name,
                "rings": [[[_r(x), _r(y)] for x, y in ring] for ring in z.rings],
            }
            for z in plant.zones.values()
        ],
        "connections": [
            {"zones": sorted(key), "opening": [[_r(v) for v in op.p0], [_r(v) for v in op.p1]], "source": op.source}
            for key, op in plant.openings.items()
        ],
        "nodes": [{"id": nid, "x": _r(x), "y": _r(y)} for nid, (x, y) in plant.nodes.items()],
        "segments": [
            {
                "id": s.id,
                "kind": s.kind,
                "direction": "forward" if s.direction > 0 else "reverse",
                "from_node": s.from_node,
                "to_node": s.to_node,
                "zone": s.zone,
                "control_points": [[_r(x), _r(y)] for x, y in s.curve.control_points],
                "length": _r(s.curve.length),
                "max_curvature": _r(s.curve.max_curvature()),
            }
            for s in plant.segments.values()
        ],
        "corridor_chains": [
            {"corridor": c.corridor, "from": c.a, "to": c.b, "segments": list(c.segments), "length": _r(c.length)}
            for c in plant.chains.values()
        ],
        "stations": [
            {
                "id": st.id,
                "name": st.name,
                "pose": [_r(v) for v in st.pose],
                "node": st.node,
                "zone": st.zone,
                "entry": list(st.entry),
                "exit": list(st.exit),
                "attachment": [_r(v) for v in st.attachment],
                "detachment": [_r(v) for v in st.detachment],
            }
            for st in plant.stations.values()
        ],
        "warnings": list(plant.warnings),
    }
    return doc


def run_show(args: argparse.Namespace) -> int:
    from corridor.service.commands.plan import load_plant_arg

    args.plant = args.plant_path or args.plant
    plant = load_plant_arg(args)
    doc = plant_document(plant)
    if args.json:
        json.dump(doc, sys.stdout, indent=2)
        sys.stdout.write("\n")
        return 0
    m = doc["map"]
    print(f"plant {doc['name']} (version {doc['version']}) from {doc['source']}")
    print(f"map {m['yaml']}: {m['cols']}x{m['rows']} cells at {m['resolution']} m, origin {m['origin']}")
    for v in doc["vehicles"]:
        print(f"vehicle {v['name']}: R_min {v['min_turning_radius']} m, footprint {v['footprint']}")
    print(
        f"{len(doc['zones'])} zones, {len(doc['connections'])} connections, {len(doc['nodes'])} nodes, "
        f"{len(doc['segments'])} segments, {len(doc['corridor_chains'])} corridor chains"
    )
    for st in doc["stations"]:
        print(f"station {st['id']:>4} in {st['zone']}: pose {st['pose']}, node {st['node']}")
    for w in doc["warnings"]:
        print(f"warning: {w}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``plant show``."""
    from corridor.service.commands.parsers import add_actions, add_command
    from corridor.service.commands.plan import add_plant_arguments

    kinds = add_actions(
        sub, "plant", "inspect, export, import, draft or prepare a plant", "plant_command",
        description="Inspect a plant (show), write it in another format (export), make one from a LIF or\n"
        "GeoJSON layout (import) or from a ROS map (draft); write its prepared legs beside it (prepare).",
        examples=["corridor plant show --json", "corridor plant export --format lif --output plant.lif.json",
                  "corridor plant draft map.yaml --footprint '[[0,-0.3],[0.6,-0.3],[0.6,0.3],[0,0.3]]' "
                  "--turning-radius 0.6 --output plant.yaml"],
    )
    show = add_command(
        kinds, "show", "the resolved plant (map, vehicles, zones, nodes, segments, stations)",
        "Print the plant as the planner resolved it: the map, vehicle profiles, zones, nodes, segments,\n"
        "corridor chains and stations (--json: a document other tools can check paths against).",
        ["corridor plant show", "corridor plant show --plant maps/warehouse_plant.yaml --json"],
    )
    show.add_argument("plant_path", nargs="?", default=None, metavar="PLANT", help="plant file (default: embedded)")
    add_plant_arguments(show)
    show.add_argument("--json", action="store_true", help="print JSON")
    show.set_defaults(func=run_show)
    from corridor.service.commands.interchange import add_plant_actions

    add_plant_actions(kinds)
    from corridor.service.commands.draft import add_draft_parser

    add_draft_parser(kinds)
    from corridor.service.commands.prepare import add_prepare_parser

    add_prepare_parser(kinds)
