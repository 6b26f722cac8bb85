"""Roadmap construction at load time: zones and their openings, the topology, Bezier segments
and the segment graph, corridor chains, stations (entry/exit walks) and the route graph."""

from __future__ import annotations

import math

import networkx as nx
import numpy as np

from corridor.schemas.plant_file import PlantFile

from ..bezier import Bezier
from ..geometry import point_segment_distance
from ..grid_map import GridMap
from ..zones import Zone, derive_opening, rect_ring
from .lanes import concat_segment_poses
from .model import CorridorChain, Plant, Segment, Station, canonical_id
from .routing import area_edge_weight

_sid = canonical_id


def _free_cells(grid: GridMap):
    def is_free(points: np.ndarray) -> np.ndarray:
        pts = np.asarray(points, dtype=float)
        poses = np.column_stack([pts, np.zeros(len(pts))])
        local = grid.poses_world_to_local(poses)
        col = np.floor(local[:, 0] / grid.resolution).astype(np.int64)
        row = np.floor(local[:, 1] / grid.resolution).astype(np.int64)
        inside = (row >= 0) & (row < grid.rows) & (col >= 0) & (col < grid.cols)
        out = np.zeros(len(pts), dtype=bool)
        out[inside] = grid.occupied[row[inside], col[inside]] == 0
        return out

    return is_free


def build_roadmap(plant: Plant, model: PlantFile) -> None:
    """Zones, openings, topology, segments, segment graph, chains, stations and route graph."""
    spacing = plant.profile().params.path_spacing
    for z in model.zones:
        rings = (rect_ring(*z.rect),) if z.rect is not None else (np.array(z.polygon, dtype=float),)
        rings += tuple(np.array(h, dtype=float) for h in z.holes)
        plant.zones[_sid(z.id)] = Zone(_sid(z.id), z.kind, rings, z.name)
        plant.topology.add_node(_sid(z.id), kind=z.kind)
    is_free = _free_cells(plant.grid)
    for c in model.connections:
        a, b = _sid(c.zones[0]), _sid(c.zones[1])
        op = derive_opening(
            plant.zones[a],
            plant.zones[b],
            explicit=c.opening,
            is_free=is_free,
            spacing=plant.grid.resolution / 2,
        )
        if op is None:
            plant.problems.append(
                f"connection {a}-{b}: the zones neither touch nor overlap with free space between them; "
                "give 'opening: [[x1, y1], [x2, y2]]'"
                if c.opening is None
                else f"connection {a}-{b}: the given opening {[list(p) for p in c.opening]} has no free cell"
            )
            plant.topology.add_edge(a, b, opening=None)
            continue
        plant.openings[frozenset((a, b))] = op
        plant.topology.add_edge(a, b, opening=op)
    for n in model.nodes:
        plant.nodes[n.id] = (float(n.x), float(n.y))
        plant.segment_graph.add_node(n.id, x=float(n.x), y=float(n.y))
    for s in model.segments:
        direction = 1 if s.direction == "forward" else -1
        curve = Bezier(np.array(s.control_points, dtype=float), direction)
        seg = Segment(
            _sid(s.id),
            s.kind,
            direction,
            s.from_node,
            s.to_node,
            curve,
            None if s.zone is None else _sid(s.zone),
            curve.sample(spacing),
        )
        plant.segments[seg.id] = seg
        plant.segment_graph.add_edge(s.from_node, s.to_node, key=seg.id, kind=s.kind, direction=direction)
    _build_chains(plant)
    _build_stations(plant, model)
    _build_route_graph(plant)


def _walk(plant: Plant, start: int, kind: str, forward: bool) -> tuple[list[Segment], str | None]:
    """Follow segments of ``kind`` from a node (forward: out-edges; else in-edges, reversed order)."""
    out: list[Segment] = []
    node, seen = start, {start}
    while True:
        if forward:
            cand = [plant.segments[k] for _, _, k in plant.segment_graph.out_edges(node, keys=True)]
        else:
            cand = [plant.segments[k] for _, _, k in plant.segment_graph.in_edges(node, keys=True)]
        cand = [s for s in cand if s.kind == kind]
        if not cand:
            break
        if len(cand) > 1:
            return (
                out,
                f"{len(cand)} {kind} segments {[s.id for s in cand]} {'leave' if forward else 'reach'} node {node}",
            )
        seg = cand[0]
        out.append(seg)
        node = seg.to_node if forward else seg.from_node
        if node in seen:
            return out, f"{kind} segments form a loop through node {node}"
        seen.add(node)
    if not forward:
        out.reverse()
    return out, None


def _build_stations(plant: Plant, model: PlantFile) -> None:
    for st in model.stations:
        sid = _sid(st.id)
        pose = (float(st.pose[0]), float(st.pose[1]), float(st.pose[2]))
        entry: list[Segment] = []
        exit_: list[Segment] = []
        if st.node is not None:
            entry, err = _walk(plant, st.node, "entry", forward=False)
            if err:
                plant.problems.append(f"station {sid}: {err}")
            exit_, err = _walk(plant, st.node, "exit", forward=True)
            if err:
                plant.problems.append(f"station {sid}: {err}")
        attachment = entry[0].start_pose if entry else pose
        detachment = exit_[-1].end_pose if exit_ else pose
        zone = plant.area_of(pose[0], pose[1])
        plant.stations[sid] = Station(
            sid,
            pose,
            st.node,
            st.name,
            tuple(s.id for s in entry),
            tuple(s.id for s in exit_),
            attachment,
            detachment,
            concat_segment_poses(entry) if entry else None,
            concat_segment_poses(exit_) if exit_ else None,
            zone,
            plant.area_of(detachment[0], detachment[1]),
            plant.area_of(attachment[0], attachment[1]),
        )


#: A lane end (first point of a lane without a predecessor, last point of one without a successor)
#: must lie within this distance of an opening of its corridor, or in the zone behind it.
MOUTH_REACH = 2.5


def _build_chains(plant: Plant) -> None:
    """Corridor chains: for each corridor and each ordered pair of its mouths (a, b), the shortest
    path through the corridor's lanes (its segment subgraph, which may branch and merge) from a lane
    start at mouth a to a lane end at mouth b. Lane starts and ends are assigned to the nearest
    opening; one that is far from every opening is a lane that leads nowhere (a problem)."""
    by_zone: dict[str, list[Segment]] = {}
    for seg in plant.segments.values():
        if seg.kind == "corridor" and seg.zone is not None:
            by_zone.setdefault(seg.zone, []).append(seg)
    for cid, segs in sorted(by_zone.items()):
        if cid not in plant.zones:
            continue
        sub = nx.MultiDiGraph()
        for s in segs:
            sub.add_edge(s.from_node, s.to_node, key=s.id, length=s.curve.length)
        starts = sorted(n for n in sub.nodes if sub.in_degree(n) == 0)
        ends = sorted(n for n in sub.nodes if sub.out_degree(n) == 0)
        if not starts or not ends:
            plant.problems.append(f"corridor {cid}: its segments form a loop with no start or no end")
            continue
        neighbours = sorted(plant.topology.neighbors(cid))
        start_mouth = {n: _lane_mouth(plant, cid, neighbours, sub, n, "start") for n in starts}
        end_mouth = {n: _lane_mouth(plant, cid, neighbours, sub, n, "end") for n in ends}
        for n, mouth in start_mouth.items():
            if mouth is not None:
                plant.lane_starts.setdefault((cid, mouth), []).append(n)
        for n, mouth in end_mouth.items():
            if mouth is not None:
                plant.lane_ends.setdefault((cid, mouth), []).append(n)
        simple = nx.DiGraph()
        for u, v, data in sub.edges(data=True):
            if not simple.has_edge(u, v) or simple[u][v]["length"] > data["length"]:
                simple.add_edge(u, v, length=data["length"])
        for n0 in starts:
            a = start_mouth[n0]
            if a is None:
                continue
            lengths, routes = nx.single_source_dijkstra(simple, n0, weight="length")
            for n1 in ends:
                b = end_mouth[n1]
                if b is None or b == a or n1 not in routes:
                    continue
                chain = _chain_segments(plant, sub, routes[n1])
                length = float(sum(s.curve.length for s in chain))
                key = (cid, a, b)
                if key in plant.chains and plant.chains[key].length <= length:
                    continue
                plant.chains[key] = CorridorChain(
                    cid, a, b, tuple(s.id for s in chain), concat_segment_poses(chain), length
                )


def _chain_segments(plant: Plant, sub: nx.MultiDiGraph, nodes: list[int]) -> list[Segment]:
    """The shortest segment between each consecutive pair of ``nodes``."""
    out = []
    for u, v in zip(nodes, nodes[1:], strict=False):
        keys = list(sub[u][v])
        out.append(min((plant.segments[k] for k in keys), key=lambda s: s.curve.length))
    return out


def _lane_mouth(plant: Plant, cid: str, neighbours: list[str], sub: nx.MultiDiGraph, node: int, role: str):
    """The neighbouring zone whose opening is nearest to a lane start/end node, or None (then a
    problem: the lane leads nowhere) when the node is farther than MOUTH_REACH from every opening
    and not inside a neighbouring zone."""
    point = np.array(plant.nodes[node])
    best = _nearest_opening(plant, cid, neighbours, point)
    if best is None:
        plant.problems.append(f"corridor {cid}: lane {role} node {node} {_xy(point)}: corridor has no opening")
        return None
    dist = point_segment_distance(
        point, plant.openings[frozenset((cid, best))].p0, plant.openings[frozenset((cid, best))].p1
    )
    inside_neighbour = any(plant.zones[nb].contains(*point) for nb in neighbours if nb in plant.zones)
    if dist <= MOUTH_REACH or (inside_neighbour and not plant.zones[cid].contains(*point)):
        return best
    if role == "end":
        segs = [k for _, _, k in sub.in_edges(node, keys=True)]
        what = f"segment(s) {segs} end at node {node} {_xy(point)}"
    else:
        segs = [k for _, _, k in sub.out_edges(node, keys=True)]
        what = f"segment(s) {segs} start at node {node} {_xy(point)}"
    near = _nearest_node(plant, node, point)
    hint = f"; nearest other node {near[0]} is {near[1]:.3f} m away" if near else ""
    plant.problems.append(
        f"corridor {cid}: lane leads nowhere: {what} with no {'successor' if role == 'end' else 'predecessor'} "
        f"lane, {dist:.3f} m from the nearest opening (to {best}, limit {MOUTH_REACH:g} m){hint}"
    )
    return None


def _xy(p) -> str:
    return f"({float(p[0]):.3f}, {float(p[1]):.3f})"


def _nearest_node(plant: Plant, node: int, point: np.ndarray) -> tuple[int, float] | None:
    best = None
    for other, xy in plant.nodes.items():
        if other == node:
            continue
        d = math.hypot(xy[0] - point[0], xy[1] - point[1])
        if best is None or d < best[1]:
            best = (other, d)
    return best


def _nearest_opening(plant: Plant, cid: str, neighbours: list[str], point: np.ndarray) -> str | None:
    best, best_d = None, math.inf
    for nb in neighbours:
        op = plant.openings.get(frozenset((cid, nb)))
        if op is None:
            continue
        d = point_segment_distance(point, op.p0, op.p1)
        if d < best_d:
            best, best_d = nb, d
    return best


def _build_route_graph(plant: Plant) -> None:
    g = plant.route_graph
    chained = {key[0] for key in plant.chains}
    for zid, zone in plant.zones.items():
        if zid not in chained:
            g.add_node(zid, kind=zone.kind)
    for a, b, data in plant.topology.edges(data=True):
        if data.get("opening") is None:
            continue
        if a in g and b in g:
            w = area_edge_weight(plant.zones, plant.openings, a, b)
            g.add_edge(a, b, weight=w)
            g.add_edge(b, a, weight=w)
    by_entry: dict[tuple[str, str], list[tuple[tuple[str, str, str], CorridorChain]]] = {}
    for key, chain in plant.chains.items():
        by_entry.setdefault((key[0], key[1]), []).append((key, chain))
    for key, chain in plant.chains.items():
        cid, a, b = key
        g.add_node(key, kind="chain")
        start, end = np.array(chain.start_pose[:2]), np.array(chain.end_pose[:2])
        if a in g:
            g.add_edge(a, key, weight=float(np.hypot(*(plant.zones[a].centroid - start))))
        if b in g:
            g.add_edge(key, b, weight=chain.length + float(np.hypot(*(end - plant.zones[b].centroid))))
        # corridor joined directly to another chained corridor
        for other_key, other in by_entry.get((b, cid), ()):
            gap = float(np.hypot(*(np.array(other.start_pose[:2]) - end)))
            g.add_edge(key, other_key, weight=chain.length + gap)
