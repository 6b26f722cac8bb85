"""GeoJSON (our QGIS export, possibly edited in QGIS) -> plant files, pure Python. See docs/interchange.md.

Features by their ``layer`` property: ``zone`` (Polygon or single-part MultiPolygon: first ring
the outline, the others holes; ``shape: rect`` with an axis-aligned 4-corner outline becomes a
``rect``), ``node`` and ``station`` (Point), ``lane`` (LineString or single-part MultiLineString).
A lane whose geometry still follows its ``control_points`` property keeps them exactly; a lane
redrawn in QGIS (or without control points) gets the Bezier fitted to its line within the
tolerance (noted). The rest of the plant comes from the ``corridorPlant`` foreign member, which
QGIS drops when it saves: then from a base plant. Problems are raised at once as LayoutError.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from typing import Any

from .lif_import import LayoutError, finite, plant_header
from .nurbs_bezier import FIT_TOLERANCE, bezier_point, polyline_nurbs, to_bezier

#: A lane whose line vertices lie within this of its control points' Bezier samples is unedited
#: (m; the export rounds samples to 0.1 mm).
UNEDITED = 0.001
LAYERS = ("zone", "lane", "node", "station")
#: Layers the export writes that a plant derives again when it loads: read past.
DERIVED_LAYERS = ("opening",)


def is_feature_collection(doc: Any) -> bool:
    """True for a GeoJSON FeatureCollection."""
    return isinstance(doc, dict) and doc.get("type") == "FeatureCollection"


def plant_from_geojson(
    doc: Any, *, map_path: str, base: Mapping[str, Any] | None = None, tolerance: float = FIT_TOLERANCE
) -> tuple[dict[str, Any], list[str]]:
    """A plant document from a GeoJSON FeatureCollection of our layers, and notes."""
    problems: list[str] = []
    notes: list[str] = []
    if not is_feature_collection(doc) or not isinstance(doc.get("features"), list):
        raise LayoutError(["not a GeoJSON FeatureCollection with a features list"], "GeoJSON")
    if not any(isinstance(f, dict) and isinstance(f.get("properties"), dict) and "layer" in f["properties"]
               for f in doc["features"]):
        raise LayoutError(["no feature has a layer property: not a corridor GeoJSON (plant export --format "
                           "geojson); Nav2 route graphs are export-only"], "GeoJSON")
    ext = doc.get("corridorPlant") if isinstance(doc.get("corridorPlant"), dict) else None
    plant = plant_header(ext, base, map_path, f"GeoJSON {doc.get('name')!r}", doc.get("name"), notes, problems)
    layers: dict[str, list[tuple[str, dict, dict]]] = {k: [] for k in LAYERS}
    for i, f in enumerate(doc["features"]):
        props = f.get("properties") if isinstance(f, dict) else None
        geom = f.get("geometry") if isinstance(f, dict) else None
        layer = props.get("layer") if isinstance(props, dict) else None
        if layer in DERIVED_LAYERS:
            continue
        if layer not in LAYERS or not isinstance(geom, dict):
            problems.append(f"features[{i}]: needs a geometry and a layer property ({', '.join(LAYERS)}), "
                            f"got layer {layer!r}")
            continue
        label = f"{layer} {props.get('id')!r}" if props.get("id") is not None else f"features[{i}] ({layer})"
        layers[layer].append((label, props, geom))
    if layers["zone"]:
        plant["zones"] = [z for z in (_zone(*item, problems) for item in layers["zone"]) if z is not None]
    nodes = [n for n in (_node(*item, problems) for item in layers["node"]) if n is not None]
    positions = {n["id"]: (n["x"], n["y"]) for n in nodes}
    planning = plant.get("planning") if isinstance(plant.get("planning"), dict) else {}
    join_tol = float(planning.get("join_position_tolerance", 0.02))
    segments = [s for s in (_lane(*item, positions, join_tol, tolerance, notes, problems)
                            for item in layers["lane"]) if s is not None]
    stations = [s for s in (_station(*item, problems) for item in layers["station"]) if s is not None]
    if problems:
        raise LayoutError(problems, "GeoJSON")
    plant["nodes"], plant["segments"], plant["stations"] = nodes, segments, stations
    return plant, notes


def _single(geom: dict, kind: str, label: str, problems: list[str]) -> Any:
    """The coordinates of a ``kind`` geometry, or of a one-part Multi``kind`` (as QGIS saves)."""
    coords = geom.get("coordinates")
    if geom.get("type") == kind:
        return coords
    if geom.get("type") == f"Multi{kind}" and isinstance(coords, list) and len(coords) == 1:
        return coords[0]
    problems.append(f"{label}: geometry must be a {kind} (or a one-part Multi{kind}), got {geom.get('type')!r}")
    return None


def _points(value: Any) -> list[list[float]] | None:
    if not isinstance(value, list) or not all(
        isinstance(p, list) and len(p) >= 2 and finite(p[0]) and finite(p[1]) for p in value
    ):
        return None
    return [[float(p[0]), float(p[1])] for p in value]


def _integer(value: Any) -> int | None:
    if isinstance(value, bool):
        return None
    if isinstance(value, int):
        return value
    if isinstance(value, float) and value.is_integer():
        return int(value)
    if isinstance(value, str) and value.strip().lstrip("-").isdigit():
        return int(value)
    return None


def _zone(label: str, props: dict, geom: dict, problems: list[str]) -> dict | None:
    rings = _single(geom, "Polygon", label, problems)
    if rings is None:
        return None
    parsed = [_points(r) for r in rings] if isinstance(rings, list) and rings else [None]
    if any(r is None or len(r) < 4 or r[0] != r[-1] for r in parsed):
        problems.append(f"{label}: every ring must be a closed list of at least 4 [x, y] points")
        return None
    outer, *holes = [r[:-1] for r in parsed]
    zone: dict[str, Any] = {"id": props.get("id"), "kind": props.get("kind")}
    if props.get("name"):
        zone["name"] = props["name"]
    xs, ys = [p[0] for p in outer], [p[1] for p in outer]
    box = [min(xs), min(ys), max(xs), max(ys)]
    corners = [[box[0], box[1]], [box[2], box[1]], [box[2], box[3]], [box[0], box[3]]]
    if props.get("shape") == "rect" and not holes and outer == corners:
        zone["rect"] = box
    else:
        zone["polygon"] = outer
        if holes:
            zone["holes"] = holes
    return zone


def _node(label: str, props: dict, geom: dict, problems: list[str]) -> dict | None:
    xy = _single(geom, "Point", label, problems)
    nid = _integer(props.get("id"))
    if nid is None:
        problems.append(f"{label}: a node id must be an integer, got {props.get('id')!r}")
        return None
    if _points([xy]) is None:
        problems.append(f"{label}: coordinates must be [x, y], got {xy!r}")
        return None
    return {"id": nid, "x": float(xy[0]), "y": float(xy[1])}


def _station(label: str, props: dict, geom: dict, problems: list[str]) -> dict | None:
    xy = _single(geom, "Point", label, problems)
    if _points([xy]) is None or not finite(props.get("theta")):
        problems.append(f"{label}: needs Point coordinates [x, y] and a finite theta, got {xy!r} and "
                        f"theta {props.get('theta')!r}")
        return None
    station: dict[str, Any] = {"id": props.get("id"), "pose": [float(xy[0]), float(xy[1]), float(props["theta"])]}
    if props.get("node") is not None:
        node = _integer(props["node"])
        if node is None:
            problems.append(f"{label}: node must be an integer node id, got {props['node']!r}")
            return None
        station["node"] = node
    if props.get("name"):
        station["name"] = props["name"]
    return station


def _lane(label, props, geom, positions, join_tol, tolerance, notes, problems) -> dict | None:
    line = _points(_single(geom, "LineString", label, problems))
    if line is None or len(line) < 2:
        problems.append(f"{label}: a lane needs a line of at least 2 [x, y] points")
        return None
    ends = []
    for key in ("from_node", "to_node"):
        node = _integer(props.get(key))
        if node is None or node not in positions:
            problems.append(f"{label}: {key} {props.get(key)!r} is not a node of the file")
        ends.append(node)
    if any(e is None or e not in positions for e in ends):
        return None
    raw = props.get("control_points")
    if isinstance(raw, str):  # QGIS may keep a nested list attribute as JSON text
        try:
            raw = json.loads(raw)
        except ValueError:
            raw = None
    control = _points(raw)
    if control is not None and len(control) >= 2 and _follows(line, control):
        points = control
    else:
        try:
            conv = to_bezier(polyline_nurbs(line), tolerance)
        except ValueError as exc:
            problems.append(f"{label}: its line (redrawn, or without control points) as one Bezier: {exc}")
            return None
        points = [list(p) for p in conv.control_points]
        notes.append(f"{label}: line redrawn (or no control points): {conv.note.split('-> ')[-1]}")
    for node, p, which in ((ends[0], points[0], "starts"), (ends[1], points[-1], "ends")):
        gap = math.dist(p, positions[node])
        if gap > join_tol:
            problems.append(f"{label}: {which} at ({p[0]:.3f}, {p[1]:.3f}), {gap:.3f} m from its node {node} "
                            f"(tolerance {join_tol} m): move the node or the line end")
            return None
    seg: dict[str, Any] = {"id": props.get("id"), "kind": props.get("kind"),
                           "direction": props.get("direction") or "forward",
                           "from_node": ends[0], "to_node": ends[1], "control_points": points}
    if props.get("zone") is not None:
        seg["zone"] = props["zone"]
    return seg


def _follows(line: list[list[float]], control: list[list[float]]) -> bool:
    """True when the lane's line is still the export's sampling of its control points' Bezier
    (vertex k at parameter k / (n - 1), within UNEDITED)."""
    n = len(line) - 1
    pts = [tuple(p) for p in control]
    return all(math.dist(p, bezier_point(pts, k / n)) <= UNEDITED for k, p in enumerate(line))
