"""A small generated plant for the plant/planner tests (test_plant*.py, test_planners.py,
test_cli_plan.py; the builder's own test is in test_plant.py).

Layout (30 m x 14 m at 0.05 m): room A (x 0.5..10) and room B (x 16..29.5) joined by two 2 m
corridors C1 (y 3..5) and C2 (y 9..11) with a forward chain in each direction; station 1 on A's
top wall, stations 2 (top) and 3 (bottom) in B, each with a reverse entry and a forward exit.
"""

from __future__ import annotations

import copy
import math
from pathlib import Path

import numpy as np
import yaml

from corridor.core.grid_map import GridMap, save_ros_map

RES = 0.05
W, H = 30.0, 14.0
K = 0.5523
TURN = 2.6
REAR = 0.4


def _pt(p) -> list[float]:
    return [round(float(p[0]), 4), round(float(p[1]), 4)]


def add_station_lanes(nodes: list, segments: list, sid: int, dock, approach, depart, entry, exit_) -> None:
    """Nodes ``sid`` (dock), ``sid + 20`` (attach), ``sid + 40`` (detach) and the reverse entry and
    forward exit segments of station ``sid`` with the given control points."""
    nodes += [
        {"id": sid, "x": float(dock[0]), "y": round(float(dock[1]), 4)},
        {"id": sid + 20, **dict(zip("xy", _pt(approach), strict=True))},
        {"id": sid + 40, **dict(zip("xy", _pt(depart), strict=True))},
    ]
    segments.append(
        {
            "id": f"entry{sid}",
            "kind": "entry",
            "direction": "reverse",
            "from_node": sid + 20,
            "to_node": sid,
            "control_points": [_pt(p) for p in entry],
        }
    )
    segments.append(
        {
            "id": f"exit{sid}",
            "kind": "exit",
            "direction": "forward",
            "from_node": sid,
            "to_node": sid + 40,
            "control_points": [_pt(p) for p in exit_],
        }
    )


def base_description(corridor_width: float = 2.0, corridors: tuple[str, ...] = ("C1", "C2")) -> dict:
    """The plant description: rooms, corridors, stations (geometry in metres)."""
    return {
        "rooms": {"A": (0.5, 0.5, 10.0, 13.5), "B": (16.0, 0.5, 29.5, 13.5)},
        "corridors": {cid: y for cid, y in (("C1", 4.0), ("C2", 10.0)) if cid in corridors},
        "corridor_width": corridor_width,
        "stations": {1: ("A", 5.0, "top", "west"), 2: ("B", 23.0, "top", "east"), 3: ("B", 23.0, "bottom", "west")},
    }


def build(desc: dict) -> tuple[np.ndarray, dict]:
    """Occupancy grid (row 0 = lowest y) and the plant-file dict."""
    rows, cols = round(H / RES), round(W / RES)
    occ = np.ones((rows, cols), dtype=np.uint8)

    def cells(x0, y0, x1, y1):
        return slice(round(y0 / RES), round(y1 / RES)), slice(round(x0 / RES), round(x1 / RES))

    zones, connections, nodes, segments, stations = [], [], [], [], []
    for zid, rect in desc["rooms"].items():
        occ[cells(*rect)] = 0
        zones.append({"id": zid, "kind": "machine_area", "rect": list(rect)})
    half = desc["corridor_width"] / 2
    nid = 100
    for cid, yc in desc["corridors"].items():
        rect = (10.0, yc - half, 16.0, yc + half)
        occ[cells(*rect)] = 0
        zones.append({"id": cid, "kind": "corridor", "rect": list(rect)})
        connections += [{"zones": ["A", cid]}, {"zones": [cid, "B"]}]
        for tag, xs, xe in (("A>B", 8.5, 17.5), ("B>A", 17.5, 8.5)):
            nodes += [{"id": nid, "x": xs, "y": yc}, {"id": nid + 1, "x": xe, "y": yc}]
            segments.append(
                {
                    "id": f"{cid}:{tag}",
                    "kind": "corridor",
                    "direction": "forward",
                    "from_node": nid,
                    "to_node": nid + 1,
                    "control_points": [[xs, yc], [xe, yc]],
                    "zone": cid,
                }
            )
            nid += 2
    for sid, (room, xc, wall, side) in desc["stations"].items():
        x0, y0, x1, y1 = desc["rooms"][room]
        if wall == "bottom":
            occ[cells(xc - 1.5, y0, xc + 1.5, y0 + 2.0)] = 1
            up, yd = 1.0, y0 + 2.0 + 0.3 + REAR
        else:
            occ[cells(xc - 1.5, y1 - 2.0, xc + 1.5, y1)] = 1
            up, yd = -1.0, y1 - 2.0 - 0.3 - REAR
        s = 1.0 if side == "east" else -1.0
        dock = np.array([xc, yd])
        approach = dock + np.array([s * TURN, up * TURN])
        depart = dock + np.array([-s * (TURN + 0.4), up * (TURN + 0.8)])
        entry = [approach, approach - [s * K * TURN, 0.0], dock + [0.0, up * K * TURN], dock]
        exit_ = [dock, dock + [0.0, up * K * (TURN + 0.8)], depart + [s * K * (TURN + 0.4), 0.0], depart]
        add_station_lanes(nodes, segments, sid, (xc, yd), approach, depart, entry, exit_)
        stations.append({"id": sid, "pose": [xc, round(yd, 4), math.pi / 2 * up], "node": sid})
    for extra in desc.get("blocks", []):
        occ[cells(*extra)] = 1
    occ[cells(0, 0, W, 0.5)] = 1
    occ[cells(0, H - 0.5, W, H)] = 1
    plant = {
        "name": "small",
        "map": "small_map.yaml",
        "vehicles": [
            {
                "name": "forklift",
                "rectangle": {"length": 1.8, "width": 1.0, "rear_overhang": REAR},
                "min_turning_radius": 1.6,
                "search": {"max_planning_time": 10.0},
            }
        ],
        "zones": zones,
        "connections": connections,
        "nodes": nodes,
        "segments": segments,
        "stations": stations,
        # the paper's algorithms as published (pinned waypoints, no alternatives): the tests on this
        # plant check Algorithms 1 and 2 step by step; the junction and shipped plants use the defaults
        "planning": {"waypoint_position_tolerance": 0.0, "fewest_manoeuvres": False},
    }
    return occ, plant


def write_plant(folder: Path, plant: dict, occupied: np.ndarray, name: str = "small_plant.yaml") -> Path:
    """Write map and plant file into ``folder``; returns the plant file path."""
    folder.mkdir(parents=True, exist_ok=True)
    save_ros_map(GridMap.from_array(occupied, RES), folder / "small_map.yaml")
    path = folder / name
    path.write_text(yaml.safe_dump(plant, sort_keys=False))
    return path


def small_plant_file(folder: Path, mutate=None, **desc_kwargs) -> Path:
    """Generate the small plant (optionally edited by ``mutate(plant_dict)``) into ``folder``."""
    occ, plant = build(base_description(**desc_kwargs))
    plant = copy.deepcopy(plant)
    if mutate is not None:
        mutate(plant)
    return write_plant(folder, plant, occ)


def segment(plant: dict, sid: str) -> dict:
    return next(s for s in plant["segments"] if s["id"] == sid)
