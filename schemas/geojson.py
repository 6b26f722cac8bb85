"""A plant as GeoJSON for QGIS (and any GIS), pure Python. See docs/interchange.md.

One FeatureCollection in the plant's map frame, in metres. Each feature's ``layer`` property
says what it is: ``zone`` (Polygon with its holes), ``lane`` (LineString along a segment's Bezier,
sampled every <= ``LANE_STEP`` m, in driving order from ``from_node`` to ``to_node``), ``node``
(Point), ``station`` (Point at the docking pose, heading in ``theta``), ``opening`` (LineString
across the free space between two connected zones, derived by the loaded plant; export only); points, rings and
control points are exact, lane samples rounded to 0.1 mm. The ``crs`` member is the
legacy GeoJSON 2008 form naming EPSG:3857, as the Nav2 route graphs do, so QGIS treats the
coordinates as planar metres (do not reproject: they are not geographic).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from .nurbs_bezier import sample_bezier
from .plant_file import PlantFile

#: Lane sampling step (m) and coordinate rounding (decimals: 0.1 mm).
LANE_STEP = 0.1
DECIMALS = 4
CRS_METRES = {"type": "name", "properties": {"name": "urn:ogc:def:crs:EPSG::3857"}}


def _xy(p: Sequence[float]) -> list[float]:
    return [round(float(p[0]), DECIMALS), round(float(p[1]), DECIMALS)]


def closed(ring: Sequence[Sequence[float]]) -> list[list[float]]:
    """A GeoJSON linear ring: the vertices (exact), the first repeated at the end."""
    pts = [[float(p[0]), float(p[1])] for p in ring]
    return pts + [pts[0]] if pts and pts[0] != pts[-1] else pts


def zone_rings(zone: Any) -> list[list[list[float]]]:
    """The exterior ring and the holes of a plant-file zone (a rect as its 4 corners, counter-clockwise
    from (x_min, y_min))."""
    if zone.rect is not None:
        x0, y0, x1, y1 = zone.rect
        outer = [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
    else:
        outer = zone.polygon
    return [closed(outer)] + [closed(h) for h in zone.holes]


def lane_points(control_points: Sequence[Sequence[float]], step: float = LANE_STEP) -> list[list[float]]:
    """Points along a Bezier segment, at most ``step`` apart (parameter steps halved until so)."""
    ctrl = [tuple(p) for p in control_points]
    if len(ctrl) == 2:
        return [_xy(p) for p in ctrl]
    polygon = sum(math.dist(a, b) for a, b in zip(ctrl, ctrl[1:], strict=False))
    n = max(2, math.ceil(polygon / step))
    pts = sample_bezier(ctrl, n)
    while n < 65536 and max(math.dist(a, b) for a, b in zip(pts, pts[1:], strict=False)) > step:
        n *= 2
        pts = sample_bezier(ctrl, n)
    return [_xy(p) for p in pts]


def feature(geometry_type: str, coordinates: Any, properties: dict[str, Any]) -> dict[str, Any]:
    """One GeoJSON Feature."""
    geometry = {"type": geometry_type, "coordinates": coordinates}
    return {"type": "Feature", "properties": properties, "geometry": geometry}


def opening_feature(a: Any, b: Any, p0: Sequence[float], p1: Sequence[float], heading_into_b: float,
                    source: str) -> dict[str, Any]:
    """One ``opening`` feature: the free-space segment between zones ``a`` and ``b`` that the
    waypoint planner crosses (derived when a plant loads; export only)."""
    width = math.dist(p0, p1)
    return feature("LineString", [_xy(p0), _xy(p1)], {"layer": "opening", "id": f"{a}|{b}", "a": a, "b": b,
                                                      "width": round(width, 4), "heading_into_b": heading_into_b,
                                                      "source": source})


def geojson_from_plant(model: PlantFile, openings: Sequence[dict[str, Any]] = ()) -> dict[str, Any]:
    """The QGIS FeatureCollection of a plant file model: zones, lanes, nodes, stations, the
    ``openings`` features given (:func:`opening_feature`, derived from the loaded plant), and the
    rest of the plant file in the ``corridorPlant`` foreign member (kept by our import, dropped
    by QGIS when it saves)."""
    from .lif import plant_extension

    features: list[dict[str, Any]] = []
    for z in model.zones:
        features.append(feature("Polygon", zone_rings(z), {"layer": "zone", "id": z.id, "kind": z.kind,
                                                          "name": z.name, "shape": "rect" if z.rect else "polygon"}))
    for s in model.segments:
        features.append(feature("LineString", lane_points(s.control_points), {
            "layer": "lane",
            "id": s.id,
            "kind": s.kind,
            "direction": s.direction,
            "from_node": s.from_node,
            "to_node": s.to_node,
            "zone": s.zone,
            "degree": len(s.control_points) - 1,
            "control_points": [[float(x), float(y)] for x, y in s.control_points],
        }))
    for n in model.nodes:
        features.append(feature("Point", [n.x, n.y], {"layer": "node", "id": n.id}))
    for st in model.stations:
        x, y, theta = st.pose
        features.append(feature("Point", [x, y], {"layer": "station", "id": st.id, "name": st.name,
                                                  "theta": theta, "node": st.node}))
    features.extend(openings)
    ext = plant_extension(model)
    ext.pop("zones", None)  # the zone features carry them
    return {"type": "FeatureCollection", "name": model.name, "crs": CRS_METRES, "corridorPlant": ext,
            "features": features}
