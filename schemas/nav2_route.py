"""A plant's segment graph as a Nav2 Route Server graph (GeoJSON), pure Python. See docs/interchange.md.

The Route Server's GeoJSON loader reads a FeatureCollection of Point features (nodes) and
MultiLineString features (edges) whose ``properties`` hold ``id`` (unique over nodes *and*
edges), for edges ``startid`` and ``endid``, and optionally ``frame``, ``cost``, ``overridable``
and a free-form ``metadata`` object. Plant nodes keep their number as ``id``; segment ``k`` (in
file order) gets ``id`` = ``edge_id_base`` + k, where the base is the first power of ten >= 10000
above every node number, and its plant id is in ``metadata.segment``. ``cost`` is the Bezier's
arc length (the Route Server otherwise scores the straight node-to-node distance), geometry the
sampled curve. ``metadata`` values are numbers, strings, booleans or flat lists of them, the
types Nav2's loader converts. The Route Server itself interpolates straight lines between nodes and does not
know about reverse gear: ``metadata.direction`` says which edges are driven backwards.
"""

from __future__ import annotations

import math
from typing import Any

from .geojson import CRS_METRES, feature, lane_points
from .lif import node_headings
from .nurbs_bezier import sample_bezier
from .plant_file import PlantFile

FRAME = "map"


def bezier_length(control_points: Any, samples: int = 256) -> float:
    """Arc length of a Bezier curve (polyline through ``samples`` + 1 points; exact for lines)."""
    pts = sample_bezier([tuple(p) for p in control_points], 1 if len(control_points) == 2 else samples)
    return sum(math.dist(a, b) for a, b in zip(pts, pts[1:], strict=False))


def edge_id_base(model: PlantFile) -> int:
    """The first edge id: a power of ten >= 10000 greater than every node number."""
    top = max([n.id for n in model.nodes] + [0])
    base = 10000
    while base <= top:
        base *= 10
    return base


def nav2_route_from_plant(model: PlantFile) -> dict[str, Any]:
    """The Nav2 Route Server graph of a plant file model. ValueError for a plant Nav2 cannot
    load: no segments (its loader rejects a graph without edges) or a negative node number
    (ids are unsigned there)."""
    if not model.segments:
        raise ValueError("the plant has no segments: the Nav2 Route Server rejects a graph without edges")
    negative = [n.id for n in model.nodes if n.id < 0]
    if negative:
        raise ValueError(f"node ids {negative[:5]} are negative: Nav2 route graph ids are unsigned")
    default = next((v for v in model.vehicles if v.name == model.default_vehicle), model.vehicles[0])
    stations = {st.node: st for st in model.stations if st.node is not None}
    headings = node_headings(model)
    features: list[dict[str, Any]] = []
    for n in model.nodes:
        meta: dict[str, Any] = {}
        if n.id in headings:
            meta["theta"] = headings[n.id]
        if n.id in stations:
            st = stations[n.id]
            meta.update({"station": str(st.id), "station_name": st.name, "station_pose": list(st.pose)})
        features.append(feature("Point", [float(n.x), float(n.y)], {"id": n.id, "frame": FRAME, "metadata": meta}))
    base = edge_id_base(model)
    for k, s in enumerate(model.segments):
        reverse = s.direction == "reverse"
        speed = default.speed
        limit = speed.reverse if reverse else speed.corridor if s.kind == "corridor" else speed.forward
        length = bezier_length(s.control_points)
        meta = {
            "segment": str(s.id),
            "kind": s.kind,
            "direction": s.direction,
            "length": length,
            "abs_speed_limit": limit,
        }
        if s.zone is not None:
            meta["zone"] = str(s.zone)
        features.append(feature("MultiLineString", [lane_points(s.control_points)], {
            "id": base + k,
            "startid": s.from_node,
            "endid": s.to_node,
            "cost": length,
            "overridable": True,
            "metadata": meta,
        }))
    return {"type": "FeatureCollection", "name": f"{model.name}_graph", "crs": CRS_METRES, "features": features}
