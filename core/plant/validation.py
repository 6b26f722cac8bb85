"""Plant validation checks: every finding names the element and the numbers.

``structure_problems`` checks ids and references on the parsed file (before anything is built);
``geometry_problems`` checks the built plant: segment joins, headings at shared nodes, Bezier
curvature against each profile's 1/R_min, the swept footprint of every segment against the grid
(the vehicle's footprint swept along the sampled curve, checked by the continuous collision
checker), stations inside zones and reachable, openings. ``validate_plant_file`` runs both and
collects errors and warnings without raising (``corridor validate``; in ``.report``).
"""

from __future__ import annotations

import math
from collections import Counter

import networkx as nx
import numpy as np

from corridor.schemas.plant_file import PlantFile

from ..geometry import polygon_area, wrap_angle
from ..zones import self_intersections
from .model import Plant


def _dupes(label: str, ids) -> list[str]:
    counts = Counter(str(i) for i in ids)
    return [f"duplicate {label} id {i!r} ({n} times)" for i, n in counts.items() if n > 1]


def structure_problems(model: PlantFile) -> list[str]:
    """Ids and references: duplicates, unknown ids, bad polygons."""
    out: list[str] = []
    out += _dupes("vehicle", [v.name for v in model.vehicles])
    out += _dupes("zone", [z.id for z in model.zones])
    out += _dupes("node", [n.id for n in model.nodes])
    out += _dupes("segment", [s.id for s in model.segments])
    out += _dupes("station", [s.id for s in model.stations])
    vehicles = {v.name for v in model.vehicles}
    if model.default_vehicle is not None and model.default_vehicle not in vehicles:
        out.append(f"default_vehicle {model.default_vehicle!r} is not a vehicle profile ({sorted(vehicles)})")
    zones = {str(z.id): z for z in model.zones}
    nodes = {n.id for n in model.nodes}
    seen_pairs: set[frozenset] = set()
    for i, c in enumerate(model.connections):
        a, b = str(c.zones[0]), str(c.zones[1])
        for z in (a, b):
            if z not in zones:
                out.append(f"connections[{i}] ({a}-{b}): unknown zone {z!r}")
        if a == b:
            out.append(f"connections[{i}]: zone {a!r} connected to itself")
        pair = frozenset((a, b))
        if pair in seen_pairs:
            out.append(f"connections[{i}]: duplicate connection {a}-{b}")
        seen_pairs.add(pair)
    for s in model.segments:
        for end, nid in (("from_node", s.from_node), ("to_node", s.to_node)):
            if nid not in nodes:
                out.append(f"segment {s.id}: unknown {end} {nid}")
        if s.from_node == s.to_node:
            out.append(f"segment {s.id}: from_node and to_node are both {s.from_node}")
        if s.zone is not None:
            z = zones.get(str(s.zone))
            if z is None:
                out.append(f"segment {s.id}: unknown zone {s.zone!r}")
            elif z.kind != "corridor":
                out.append(f"segment {s.id}: zone {s.zone!r} is a {z.kind}, not a corridor")
    for st in model.stations:
        if st.node is not None and st.node not in nodes:
            out.append(f"station {st.id}: unknown node {st.node}")
    for z in model.zones:
        rings = [("polygon", z.polygon)] if z.polygon is not None else []
        rings += [(f"holes[{k}]", h) for k, h in enumerate(z.holes)]
        for label, ring in rings:
            pts = np.asarray(ring, dtype=float)
            hits = self_intersections(pts)
            if hits:
                i, j = hits[0]
                n = len(pts)
                out.append(
                    f"zone {z.id}: {label} is self-intersecting: edge {i} "
                    f"{pts[i].tolist()}-{pts[(i + 1) % n].tolist()} crosses edge {j} "
                    f"{pts[j].tolist()}-{pts[(j + 1) % n].tolist()}"
                )
            area = polygon_area(pts)
            if abs(area) < 1e-9:
                out.append(f"zone {z.id}: {label} has zero area")
    return out


def _fmt(p) -> str:
    return "(" + ", ".join(f"{float(v):.3f}" for v in p) + ")"


def geometry_problems(plant: Plant) -> tuple[list[str], list[str]]:
    """Errors and warnings of a built plant (see the module docstring)."""
    errors: list[str] = []
    warnings: list[str] = []
    pos_tol, head_tol = plant.join_position_tolerance, plant.join_heading_tolerance
    # segment ends at their nodes
    for seg in plant.segments.values():
        if seg.curve.length < 1e-6:
            errors.append(f"segment {seg.id}: has zero length")
            continue
        for end, nid, pt in (
            ("start", seg.from_node, seg.curve.control_points[0]),
            ("end", seg.to_node, seg.curve.control_points[-1]),
        ):
            node = plant.nodes.get(nid)
            if node is None:
                continue
            gap = math.hypot(pt[0] - node[0], pt[1] - node[1])
            if gap > pos_tol:
                errors.append(
                    f"segment {seg.id}: does not join node {nid}: its {end} {_fmt(pt)} is {gap:.3f} m from the node "
                    f"{_fmt(node)} (tolerance {pos_tol:g} m)"
                )
    # headings at shared nodes
    g = plant.segment_graph
    for nid in g.nodes:
        ins = [plant.segments[k] for _, _, k in g.in_edges(nid, keys=True)]
        outs = [plant.segments[k] for _, _, k in g.out_edges(nid, keys=True)]
        for a in ins:
            for b in outs:
                h1, h2 = a.end_pose[2], b.start_pose[2]
                diff = abs(wrap_angle(h2 - h1))
                if diff > head_tol:
                    errors.append(
                        f"node {nid}: heading mismatch: segment {a.id} arrives with heading {h1:.3f} rad, segment "
                        f"{b.id} leaves with {h2:.3f} rad (difference {diff:.3f} > tolerance {head_tol:g} rad)"
                    )
    # curvature and swept footprint per profile
    for prof in plant.profiles.values():
        limit = plant.curvature_margin / prof.vehicle.min_turning_radius
        for seg in plant.segments.values():
            if seg.curve.length < 1e-6:
                continue
            kappa = seg.curve.max_curvature()
            if kappa > limit * (1.0 + 1e-6):
                errors.append(
                    f"segment {seg.id}: curvature {kappa:.4f} 1/m exceeds 1/R_min = {limit:.4f} 1/m of vehicle "
                    f"{prof.name} (radius {1.0 / kappa:.3f} m < {prof.vehicle.min_turning_radius:g} m)"
                )
            hits = prof.checker.path_collisions(seg.poses)
            if len(hits):
                x, y, th = seg.poses[int(hits[0]), :3]
                errors.append(
                    f"segment {seg.id}: swept footprint of vehicle {prof.name} hits an obstacle at pose "
                    f"{_fmt((x, y, th))} ({len(hits)} of {len(seg.poses)} samples)"
                )
    # stations
    for st in plant.stations.values():
        zones = plant.areas_at(st.pose[0], st.pose[1])
        if not zones and plant.zones:
            errors.append(f"station {st.id}: docking pose {_fmt(st.pose)} is outside every zone")
        for prof in plant.profiles.values():
            if not plant.grid.contains(st.pose[0], st.pose[1]):
                errors.append(f"station {st.id}: docking pose {_fmt(st.pose)} is outside the map")
                break
            if not prof.checker.pose_free(*st.pose):
                errors.append(f"station {st.id}: vehicle {prof.name} collides at the docking pose {_fmt(st.pose)}")
        if st.node is not None and st.node in plant.nodes:
            node = plant.nodes[st.node]
            gap = math.hypot(st.pose[0] - node[0], st.pose[1] - node[1])
            if gap > pos_tol:
                errors.append(
                    f"station {st.id}: docking pose {_fmt(st.pose[:2])} is {gap:.3f} m from its node {st.node} "
                    f"{_fmt(node)}"
                )
            for label, ids, pick in (
                ("entry", st.entry, lambda s: s.end_pose),
                ("exit", st.exit, lambda s: s.start_pose),
            ):
                if not ids:
                    warnings.append(f"station {st.id}: no {label} segment at node {st.node}; Hybrid A* docks directly")
                    continue
                seg = plant.segments[ids[-1] if label == "entry" else ids[0]]
                diff = abs(wrap_angle(pick(seg)[2] - st.pose[2]))
                if diff > head_tol:
                    errors.append(
                        f"station {st.id}: heading {st.pose[2]:.3f} rad differs from the {label} segment {seg.id} "
                        f"heading {pick(seg)[2]:.3f} rad at node {st.node} by {diff:.3f} rad"
                    )
        if plant.zones:
            for label, pose in (("attachment", st.attachment), ("detachment", st.detachment)):
                if plant.area_of(pose[0], pose[1]) is None:
                    errors.append(f"station {st.id}: {label} pose {_fmt(pose)} is outside every zone")
    # zones and chains
    for zid, zone in plant.zones.items():
        if plant.topology.degree(zid) == 0 and len(plant.zones) > 1:
            warnings.append(f"zone {zid}: not connected to any other zone")
        if zone.kind == "corridor" and not any(k[0] == zid for k in plant.chains):
            warnings.append(f"corridor {zid}: no corridor segments; Hybrid A* drives through it")
    errors += _lane_gaps(plant)
    # reachability between stations
    errors += _reachability(plant)
    return errors, warnings


#: Lane ends and lane starts closer than this (with similar headings) are meant to join.
GAP_LIMIT = 1.0
_GAP_HEADING = 0.5


def _lane_gaps(plant: Plant) -> list[str]:
    """Corridor lanes that end (no successor) near where another lane starts (no predecessor)
    in nearly the same heading: the lanes of a junction that do not join. One line per gap."""
    g = plant.segment_graph
    corridor = {k for k, s in plant.segments.items() if s.kind == "corridor"}
    ends = [(n, k) for n in g.nodes if g.out_degree(n) == 0 for _, _, k in g.in_edges(n, keys=True) if k in corridor]
    starts = [(n, k) for n in g.nodes if g.in_degree(n) == 0 for _, _, k in g.out_edges(n, keys=True) if k in corridor]
    out = []
    for n, k in ends:
        a = plant.segments[k].end_pose
        for m, j in starts:
            if m == n:
                continue
            b = plant.segments[j].start_pose
            gap = math.hypot(b[0] - a[0], b[1] - a[1])
            turn = abs(float(wrap_angle(b[2] - a[2])))
            if gap < GAP_LIMIT and turn < _GAP_HEADING:
                out.append(
                    f"lanes do not join: segment {k} ends at node {n} {_fmt(a[:2])} heading {a[2]:.3f} rad, segment "
                    f"{j} starts at node {m} {_fmt(b[:2])} heading {b[2]:.3f} rad, {gap:.3f} m away (limit "
                    f"{GAP_LIMIT:g} m); end one lane at the node where the other starts"
                )
    return out


def _reachability(plant: Plant) -> list[str]:
    if not plant.zones or len(plant.stations) < 2:
        return []
    starts, goals = {}, {}
    for st in plant.stations.values():
        a = plant.area_of(st.detachment[0], st.detachment[1])
        b = plant.area_of(st.attachment[0], st.attachment[1])
        if a is not None and b is not None:
            starts[st.id], goals[st.id] = a, b
    out = []
    missing: set[tuple[str, str, str]] = set()
    graph = plant.route_graph
    for sid, goal_area in goals.items():
        blocked = []
        for other, start_area in starts.items():
            if other == sid or start_area == goal_area:
                continue
            if start_area in graph and goal_area in graph and nx.has_path(graph, start_area, goal_area):
                continue
            if plant.route(start_area, goal_area) is None:
                blocked.append(other)
                missing |= _missing_crossings(plant, start_area, goal_area)
        if blocked:
            out.append(
                f"station {sid} (zone {goal_area}) is unreachable from station(s) {blocked} through the "
                "zone connections and corridor directions"
            )
    for cid, a, b in sorted(missing):
        have = sorted(f"{k[1]}>{k[2]}" for k in plant.chains if k[0] == cid)
        out.append(
            f"corridor {cid}: a zone route needs it crossed from {a} to {b}, but no lane crosses it in that "
            f"direction (its lanes cross {', '.join(have)})"
        )
    return out


def _missing_crossings(plant: Plant, start_area: str, goal_area: str) -> set[tuple[str, str, str]]:
    """Corridor crossings (corridor, from, to) without a lane on the shortest zone route that
    ignores lane directions (the crossings that make the directed route fail)."""
    open_edges = nx.Graph()
    for a, b, data in plant.topology.edges(data=True):
        if data.get("opening") is not None:
            open_edges.add_edge(a, b)
    try:
        zones = nx.shortest_path(open_edges, start_area, goal_area)
    except (nx.NetworkXNoPath, nx.NodeNotFound):
        return set()
    chained = {k[0] for k in plant.chains}
    out = set()
    for prev, cid, nxt in zip(zones, zones[1:], zones[2:], strict=False):
        if cid in chained and (cid, prev, nxt) not in plant.chains:
            out.add((cid, prev, nxt))
    return out
