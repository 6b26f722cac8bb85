"""``draft_plant``: a plant document (the plant-file schema, docs/plant-file.md) drafted from an
occupancy grid and a vehicle. Steps: clearance (distance transform), passages (corridors),
zone layout and contacts, lanes, lane checks (curvature and swept footprint), stations."""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ..bezier import Bezier
from ..collision import CollisionChecker
from ..distance import obstacle_distance
from ..errors import InputError, PlantError
from ..grid_map import GridMap
from ..vehicle import Vehicle
from .lanes import Frame, LaneBuilder, LaneSegment
from .layout import AREA, JUNCTION, PASSAGE, Contact, ZoneBox, find_contacts, layout_zones, small_components
from .merge import merge_areas
from .passages import Passage, find_passages
from .reach import linking_passages, standing_regions
from .stations import StationSpec, fit_station

#: Obstacles are grown by this much (m) before passages are detected, so dotted walls of SLAM
#: maps close; the zones are drawn in that grown map.
DETECTION_MARGIN = 0.1
#: Obstacle specks (8-connected groups of cells covering at most this side squared, m) are
#: ignored when zones are laid out (SLAM noise); lanes are still swept against them.
SPECK = 0.15
#: Free width beyond the vehicle's width a corridor needs (m, both sides together).
SIDE_CLEARANCE = 0.1
#: Quarter turns use this multiple of the minimum turning radius (a cubic's curvature peaks above 1/r).
TURN_FACTOR = 1.08


@dataclass(frozen=True)
class NarrowPassage:
    """A passage too narrow for the vehicle that links no areas: ``rect`` (x0, y0, x1, y1, m),
    ``width`` (m), ``note`` (where and why, as printed)."""

    rect: tuple[float, float, float, float]
    width: float
    note: str


@dataclass
class DraftResult:
    """The plant document, what was left out and why (``notes``), counts and step times (s);
    ``narrow``: the too-narrow passages that were left out (a warning each, also in ``notes``)."""

    document: dict
    notes: list[str] = field(default_factory=list)
    summary: dict = field(default_factory=dict)
    timings: dict = field(default_factory=dict)
    narrow: list[NarrowPassage] = field(default_factory=list)


def _r(v: float) -> float:
    return round(float(v), 4)


def draft_plant(
    grid: GridMap,
    vehicle: Vehicle,
    stations: Sequence[StationSpec] = (),
    *,
    map_ref: str,
    name: str = "draft",
    unknown_is_obstacle: bool = True,
) -> DraftResult:
    """Draft a plant for ``vehicle`` on ``grid`` (``map_ref`` = the map path as written in the
    document). A passage too narrow for the vehicle is a note unless it is the only link between
    floor the vehicle can stand on: then PlantError names it and the areas it links. Without any
    passage that fits, the plant holds machine areas and their connections only (no lanes).
    InputError for a station that cannot be fitted."""
    if abs(grid.origin_yaw) > 1e-9:
        raise InputError("map.origin", list(grid.origin), "the drafter needs a map with yaw 0")
    t0 = time.perf_counter()
    timings: dict[str, float] = {}
    notes: list[str] = []
    res = grid.resolution
    width = float(np.ptp(vehicle.collision_polygon[:, 1]))
    radius = vehicle.min_turning_radius
    min_true, max_true = width + SIDE_CLEARANCE, 2.0 * radius + width
    occupied = np.ascontiguousarray(grid.occupied)
    specks = small_components(occupied != 0, max(1, int((SPECK / res) ** 2)))
    clearance = obstacle_distance(np.where(specks, 0, occupied).astype(np.uint8), res)
    free = clearance > DETECTION_MARGIN + 1e-9
    timings["clearance"] = time.perf_counter() - t0
    t = time.perf_counter()
    grown = _grown(res)  # each wall grows by this much
    lo, hi = max(min_true - 2 * grown, res), max_true - 2 * grown
    passages = find_passages(free, res, lo, hi)
    narrow = [p for p in find_passages(free, res, res, lo - 1e-9) if p.length_cells * res >= 1.0]
    frame = Frame(grid.origin_x, grid.origin_y, res)
    if narrow:
        _refuse_narrow_links(free, clearance, narrow, frame, vehicle, min_true, map_ref)
    timings["passages"] = time.perf_counter() - t
    t = time.perf_counter()
    zones, labels = layout_zones(free, passages, math.ceil(max_true / res))
    touching = find_contacts(labels)
    contacts = _open_contacts(grid, zones, _used_contacts(zones, touching))
    _junctions_need_passages(zones, contacts, max(2, math.ceil(0.5 * width / res)))
    inscribed = _inscribed_radius(vehicle)
    zones, (contacts, touching), slivers = _drop_unreachable_areas(zones, (contacts, touching), clearance,
                                                                   inscribed - res)
    if slivers:
        notes.append(f"{slivers} machine-area sliver(s) along walls left out: every cell is closer than "
                     f"{inscribed:.2f} m (the vehicle's reference point to its outline) to an obstacle")
    rectangles = sum(z.role == AREA for z in zones)
    zones, contacts, rings = merge_areas(zones, contacts, touching)
    _name_zones(zones)
    timings["layout"] = time.perf_counter() - t
    t = time.perf_counter()
    lanes = LaneBuilder(zones, contacts, frame, TURN_FACTOR * radius).build()
    timings["lanes"] = time.perf_counter() - t
    t = time.perf_counter()
    checker = CollisionChecker(grid, vehicle)
    spacing = 0.05
    kept, dropped = _check_lanes(lanes.lanes, checker, spacing, vehicle.max_curvature)
    kept, gaps = _drop_gaps(kept)
    notes += dropped + gaps
    timings["lane_checks"] = time.perf_counter() - t
    left_out = [_narrow_passage(p, frame, min_true) for p in narrow[:20]]
    notes += [n.note for n in left_out]
    doc = _document(name, map_ref, unknown_is_obstacle, vehicle, zones, contacts, frame, lanes.nodes, kept, rings)
    t = time.perf_counter()
    _add_stations(doc, stations, checker, spacing, zones, frame, lanes.nodes)
    timings["stations"] = time.perf_counter() - t
    timings["total"] = time.perf_counter() - t0
    summary = {
        "passages": len(passages),
        "junctions": sum(z.role == JUNCTION for z in zones),
        "machine_areas": sum(z.role == AREA for z in zones),
        "area_rectangles": rectangles,
        "lanes": len(kept),
        "segments": len(doc["segments"]),
        "nodes": len(doc["nodes"]),
        "stations": len(doc["stations"]),
        "narrow": len(narrow),
        "slivers_left_out": slivers,
    }
    return DraftResult(doc, notes, summary, timings, left_out)


def _grown(res: float) -> float:
    """How far walls grow in the detection grid: the cells within DETECTION_MARGIN of an obstacle."""
    return math.floor(DETECTION_MARGIN / res + 1e-9) * res


def _narrow_text(p: Passage, frame: Frame, need: float) -> tuple[tuple[float, float, float, float], float, str]:
    """Rect (the walls across, the grown map's ends along), width and 'where and why' of a narrow passage."""
    g = _grown(frame.res)
    gx, gy = (0.0, g) if p.horizontal else (g, 0.0)
    x0, y0 = frame.ox + p.c0 * frame.res - gx, frame.oy + p.r0 * frame.res - gy
    x1, y1 = frame.ox + p.c1 * frame.res + gx, frame.oy + p.r1 * frame.res + gy
    w = (p.width_cells * frame.res) + 2 * g
    text = (
        f"passage ({x0:.2f}, {y0:.2f})-({x1:.2f}, {y1:.2f}) is about {w:.2f} m wide, narrower than the "
        f"{need:.2f} m the vehicle needs: no lane"
    )
    return (x0, y0, x1, y1), w, text


def _narrow_passage(p: Passage, frame: Frame, need: float) -> NarrowPassage:
    """The note for a narrow passage that links no areas (a dead end or a slot beside open floor)."""
    rect, w, text = _narrow_text(p, frame, need)
    return NarrowPassage(tuple(_r(v) for v in rect), _r(w), f"{text} (it links no areas: left out)")


def _refuse_narrow_links(free, clearance, narrow, frame: Frame, vehicle: Vehicle, need: float, map_ref: str) -> None:
    """PlantError when a too-narrow passage is the only link between floor regions the vehicle can
    stand on (cells with room for its width and, along one axis, its length)."""
    res = frame.res
    length = float(np.ptp(vehicle.collision_polygon[:, 0]))
    # a cell centre at clearance d lies in a gap about 2 d - res wide
    regions = standing_regions(clearance, free, 0.5 * (need + res) - 1e-9, math.ceil(length / res))
    links = linking_passages(free, regions, narrow)
    if not links:
        return
    centres = _region_centres(regions, clearance, frame)
    problems = []
    for p, linked in links[:20]:
        _, _, text = _narrow_text(p, frame, need)
        around = " and ".join(f"the floor around ({centres[k][0]:.2f}, {centres[k][1]:.2f})" for k in linked[:4])
        problems.append(f"{text}, and it is the only link between {around}")
    width = float(np.ptp(vehicle.collision_polygon[:, 1]))
    raise PlantError(
        "map",
        map_ref,
        f"the map cannot hold a lane for a {width:.2f} m wide vehicle where it needs one: {len(links)} passage(s) "
        f"narrower than the {need:.2f} m it needs are the only link between areas, e.g. {problems[0]}",
        problems,
    )


def _region_centres(regions: np.ndarray, clearance: np.ndarray, frame: Frame) -> dict[int, tuple[float, float]]:
    """Per region, the world position of its cell farthest from obstacles (the middle of a room)."""
    rr, cc = np.nonzero(regions >= 0)
    lab, d = regions[rr, cc], clearance[rr, cc]
    order = np.lexsort((-d, lab))  # by label, then clearance descending
    first = np.flatnonzero(np.r_[True, lab[order][1:] != lab[order][:-1]])
    out = {}
    for i in order[first].tolist():
        out[int(lab[i])] = (frame.ox + (cc[i] + 0.5) * frame.res, frame.oy + (rr[i] + 0.5) * frame.res)
    return out


def _used_contacts(zones: list[ZoneBox], contacts: list[Contact]) -> list[Contact]:
    """Contacts that become connections: a passage connects only across its two short ends (the
    longest contact at each end); junctions and areas across any edge."""
    def end_sides(z: ZoneBox) -> tuple[str, str]:
        return ("W", "E") if z.horizontal else ("S", "N")

    best: dict[tuple[int, str], Contact] = {}
    for ct in contacts:
        z = zones[ct.a]
        if z.role == PASSAGE and ct.side in end_sides(z):
            key = (ct.a, ct.side)
            if key not in best or (best[key].hi - best[key].lo) < (ct.hi - ct.lo):
                best[key] = ct
    allowed = {(ct.a, ct.b) for ct in best.values()}
    out = []
    for ct in contacts:
        za, zb = zones[ct.a], zones[ct.b]
        ok_a = za.role != PASSAGE or (ct.a, ct.b) in allowed and best.get((ct.a, ct.side)) == ct
        ok_b = zb.role != PASSAGE or (ct.b, ct.a) in allowed
        if ok_a and ok_b:
            out.append(ct)
    # one contact per ordered pair (the longest)
    pair: dict[tuple[int, int], Contact] = {}
    for ct in out:
        key = (ct.a, ct.b)
        if key not in pair or (pair[key].hi - pair[key].lo) < (ct.hi - ct.lo):
            pair[key] = ct
    return sorted(pair.values(), key=lambda ct: (ct.a, ct.b))


def _open_contacts(grid: GridMap, zones: list[ZoneBox], contacts: list[Contact]) -> list[Contact]:
    """Contacts whose opening, as the loader derives it from the real grid, has a free cell."""
    from ..zones import Zone, derive_opening, rect_ring

    res = grid.resolution
    occ = grid.occupied

    def is_free(points: np.ndarray) -> np.ndarray:
        col = np.floor((points[:, 0] - grid.origin_x) / res).astype(np.int64)
        row = np.floor((points[:, 1] - grid.origin_y) / res).astype(np.int64)
        inside = (row >= 0) & (row < grid.rows) & (col >= 0) & (col < grid.cols)
        out = np.zeros(len(points), dtype=bool)
        out[inside] = occ[row[inside], col[inside]] == 0
        return out

    def zone(z: ZoneBox) -> Zone:
        x0, y0 = grid.origin_x + z.c0 * res, grid.origin_y + z.r0 * res
        x1, y1 = grid.origin_x + z.c1 * res, grid.origin_y + z.r1 * res
        return Zone(str(z.index), z.kind, (rect_ring(_r(x0), _r(y0), _r(x1), _r(y1)),))

    ok: dict[frozenset, bool] = {}
    for ct in contacts:
        key = frozenset((ct.a, ct.b))
        if key not in ok:
            ok[key] = derive_opening(zone(zones[ct.a]), zone(zones[ct.b]), is_free=is_free, spacing=res / 2) is not None
    return [ct for ct in contacts if ok[frozenset((ct.a, ct.b))]]


def _inscribed_radius(vehicle: Vehicle) -> float:
    """Distance from the vehicle's reference point to the nearest edge of its collision outline
    (0 when the point lies outside it): a free pose has at least this clearance."""
    poly = np.asarray(vehicle.collision_polygon, dtype=float)
    a, b = poly, np.roll(poly, -1, axis=0)
    ab = b - a
    t = np.clip(np.einsum("ij,ij->i", -a, ab) / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-18), 0.0, 1.0)
    d = float(np.min(np.hypot(*(a + t[:, None] * ab).T)))
    x, y = poly[:, 0], poly[:, 1]
    inside = False
    for i in range(len(poly)):  # even-odd test of the origin
        j = i - 1
        if (y[i] > 0) != (y[j] > 0) and x[j] + (0 - y[j]) * (x[i] - x[j]) / (y[i] - y[j]) > 0:
            inside = not inside
    return d if inside else 0.0


def _drop_unreachable_areas(
    zones: list[ZoneBox], contact_lists: Sequence[list[Contact]], clearance: np.ndarray, min_clearance: float
) -> tuple[list[ZoneBox], list[list[Contact]], int]:
    """Leave out machine-area rectangles no free pose can have its reference point in (every cell's
    ``clearance`` below ``min_clearance``: slivers along SLAM walls) unless they touch a corridor
    zone; zones are renumbered and each list of contacts (the first: the connections) remapped.
    Returns zones, the contact lists, how many zones were dropped."""
    if min_clearance <= 0:
        return zones, list(contact_lists), 0
    next_to_corridor = {ct.a for ct in contact_lists[0] if zones[ct.b].kind == "corridor"}
    keep = [
        z for z in zones
        if z.role != AREA or z.index in next_to_corridor or clearance[z.r0 : z.r1, z.c0 : z.c1].max() >= min_clearance
    ]
    if len(keep) == len(zones):
        return zones, list(contact_lists), 0
    new_index = {z.index: k for k, z in enumerate(keep)}
    for k, z in enumerate(keep):
        z.index = k
    lists = [
        [
            Contact(new_index[ct.a], new_index[ct.b], ct.side, ct.at, ct.lo, ct.hi)
            for ct in contacts
            if ct.a in new_index and ct.b in new_index
        ]
        for contacts in contact_lists
    ]
    return keep, lists, len(zones) - len(keep)


def _junctions_need_passages(zones: list[ZoneBox], contacts: list[Contact], min_cells: int) -> None:
    """A junction rectangle that touches no passage end, or is a sliver thinner than ``min_cells``,
    is a piece of open floor: a machine area."""
    touches = {ct.a for ct in contacts if zones[ct.b].role == PASSAGE}
    for z in zones:
        if z.role == JUNCTION and (z.index not in touches or min(z.r1 - z.r0, z.c1 - z.c0) < min_cells):
            z.role = AREA


#: The validation's rule for lanes meant to join (core.plant.validation): a lane end and a lane
#: start on different nodes closer than this, with headings within _GAP_HEADING.
GAP_LIMIT, _GAP_HEADING = 1.0, 0.5


def _drop_gaps(lanes: list[list[LaneSegment]]) -> tuple[list[list[LaneSegment]], list[str]]:
    """Leave out lanes whose dangling end lies near another lane's dangling start (a gap the
    validation rejects; it happens where a lane between them was left out), until none is left."""
    notes: list[str] = []
    while True:
        out_deg: dict[int, int] = {}
        in_deg: dict[int, int] = {}
        for lane in lanes:
            for seg in lane:
                out_deg[seg.from_node] = out_deg.get(seg.from_node, 0) + 1
                in_deg[seg.to_node] = in_deg.get(seg.to_node, 0) + 1
        ends, starts = [], []
        for k, lane in enumerate(lanes):
            for seg in lane:
                if seg.to_node not in out_deg:
                    ends.append((k, seg, _end_pose(seg.control_points)))
                if seg.from_node not in in_deg:
                    starts.append((k, seg, _start_pose(seg.control_points)))
        cells: dict[tuple[int, int], list] = {}
        for item in starts:
            p = item[2]
            cells.setdefault((math.floor(p[0]), math.floor(p[1])), []).append(item)
        bad: set[int] = set()
        for k, seg, a in ends:
            cx, cy = math.floor(a[0]), math.floor(a[1])
            for dx in (-1, 0, 1):
                for dy in (-1, 0, 1):
                    for j, other, b in cells.get((cx + dx, cy + dy), ()):
                        if other.from_node == seg.to_node:
                            continue
                        gap = math.hypot(b[0] - a[0], b[1] - a[1])
                        turn = abs(math.remainder(b[2] - a[2], math.tau))
                        if gap < GAP_LIMIT and turn < _GAP_HEADING:
                            bad |= {k, j}
        if not bad:
            return lanes, notes
        for k in sorted(bad):
            notes.append(f"lane {lanes[k][0].id.split('.')[0]} left out: it would end or start next to another "
                         "lane without joining it (a lane between them did not fit)")
        lanes = [lane for k, lane in enumerate(lanes) if k not in bad]


def _start_pose(ctrl) -> tuple[float, float, float]:
    (x0, y0), (x1, y1) = ctrl[0], ctrl[1]
    return x0, y0, math.atan2(y1 - y0, x1 - x0)


def _end_pose(ctrl) -> tuple[float, float, float]:
    (x0, y0), (x1, y1) = ctrl[-2], ctrl[-1]
    return x1, y1, math.atan2(y1 - y0, x1 - x0)


def _name_zones(zones: list[ZoneBox]) -> None:
    """Stable ids: C (corridors), J (junctions), A (machine areas), numbered bottom-up, left to right."""
    prefix = {PASSAGE: "C", JUNCTION: "J", AREA: "A"}
    counters = {k: 0 for k in prefix}
    for z in sorted(zones, key=lambda z: (z.r0, z.c0, z.role)):
        counters[z.role] += 1
        z.id = f"{prefix[z.role]}{counters[z.role]}"


def _check_lanes(lanes, checker: CollisionChecker, spacing: float, kmax: float):
    """Lanes whose every segment is within the curvature limit and sweeps free; notes for the others.
    Lines are sampled directly; the curvature of a cubic is computed once per shape (the turns of
    a draft repeat: same radius, eight orientations)."""
    kept, notes = [], []
    shapes: dict[tuple, float] = {}
    for lane in lanes:
        why = None
        for seg in lane:
            ctrl = np.array(seg.control_points, dtype=float)
            if len(ctrl) == 2:
                poses = _line_poses(ctrl, spacing)
            else:
                curve = Bezier(ctrl, 1)
                key = tuple(np.round(ctrl - ctrl[0], 6).ravel())
                if key not in shapes:
                    shapes[key] = curve.max_curvature()
                if shapes[key] > kmax * 0.999:
                    why = f"segment {seg.id} curvature {shapes[key]:.3f} 1/m exceeds {kmax:.3f}"
                    break
                poses = curve.sample(spacing)
            hits = checker.path_collisions(poses)
            if len(hits):
                i = min(int(hits[0]), len(poses) - 1)
                why = f"segment {seg.id} swept footprint hits an obstacle near ({poses[i, 0]:.2f}, {poses[i, 1]:.2f})"
                break
        if why is None:
            kept.append(lane)
        else:
            notes.append(f"lane {lane[0].id.split('.')[0]} left out: {why}")
    return kept, notes


def _line_poses(ctrl: np.ndarray, spacing: float) -> np.ndarray:
    """(N, 4) forward poses along a straight segment at <= ``spacing``, both ends included."""
    d = ctrl[1] - ctrl[0]
    n = max(1, math.ceil(float(np.hypot(*d)) / spacing - 1e-9))
    t = np.linspace(0.0, 1.0, n + 1)
    out = np.empty((n + 1, 4))
    out[:, :2] = ctrl[0] + t[:, None] * d
    out[:, 2] = math.atan2(d[1], d[0])
    out[:, 3] = 1.0
    return out


def _document(name, map_ref, unknown_is_obstacle, vehicle, zones, contacts, frame, nodes, lanes, rings) -> dict:
    zone_docs = []
    for z in sorted(zones, key=lambda z: (z.id[0], int(z.id[1:]))):
        if z.index in rings:
            ring = [[_r(frame.ox + c * frame.res), _r(frame.oy + r * frame.res)] for c, r in rings[z.index]]
            zone_docs.append({"id": z.id, "kind": z.kind, "polygon": ring})
            continue
        x0, y0, x1, y1 = frame.box(z)
        zone_docs.append({"id": z.id, "kind": z.kind, "rect": [_r(x0), _r(y0), _r(x1), _r(y1)]})
    pairs = sorted({tuple(sorted((zones[ct.a].id, zones[ct.b].id))) for ct in contacts})
    segs: list[LaneSegment] = [s for lane in lanes for s in lane]
    used_nodes = sorted({s.from_node for s in segs} | {s.to_node for s in segs})
    return {
        "format": 1,
        "name": name,
        "map": map_ref,
        "unknown_is_obstacle": unknown_is_obstacle,
        "vehicles": [
            {
                "name": vehicle.name,
                "footprint": [[_r(x), _r(y)] for x, y in vehicle.footprint],
                "min_turning_radius": vehicle.min_turning_radius,
                "allow_reverse": vehicle.allow_reverse,
                "padding": vehicle.padding,
            }
        ],
        "default_vehicle": vehicle.name,
        "zones": zone_docs,
        "connections": [{"zones": list(p)} for p in pairs],
        "nodes": [{"id": n, "x": _r(nodes[n][0]), "y": _r(nodes[n][1])} for n in used_nodes],
        "segments": [
            {
                "id": s.id,
                "kind": "corridor",
                "direction": "forward",
                "from_node": s.from_node,
                "to_node": s.to_node,
                "zone": s.zone,
                "control_points": [[_r(x), _r(y)] for x, y in s.control_points],
            }
            for s in segs
        ],
        "stations": [],
        # Random poses in narrow corridors make most legs need cusps; the alternatives "fewest
        # manoeuvres" then searches cost several times the plan (docs/draft.md). Switch on to taste.
        "planning": {"fewest_manoeuvres": False},
    }


def _add_stations(doc, stations, checker, spacing, zones, frame, nodes) -> None:
    res = frame.res
    boxes = [
        (frame.ox + c0 * res, frame.oy + r0 * res, frame.ox + c1 * res, frame.oy + r1 * res)
        for z in zones
        for r0, r1, c0, c1 in (z.parts or [(z.r0, z.r1, z.c0, z.c1)])
    ]

    def in_zone(x: float, y: float) -> bool:
        return any(b[0] <= x <= b[2] and b[1] <= y <= b[3] for b in boxes)

    next_node = max(nodes, default=0) + 1
    for spec in stations:
        fit = fit_station(spec, checker, spacing, in_zone)
        x, y, th = spec.pose
        dock, outer = next_node, next_node + 1
        next_node += 2
        ox, oy = _r(fit.outer[0]), _r(fit.outer[1])
        doc["nodes"] += [{"id": dock, "x": _r(x), "y": _r(y)}, {"id": outer, "x": ox, "y": oy}]
        entry_dir, exit_dir = ("reverse", "forward") if spec.reverse else ("forward", "reverse")
        doc["segments"] += [
            {"id": f"entry{spec.id}", "kind": "entry", "direction": entry_dir, "from_node": outer, "to_node": dock,
             "control_points": [[ox, oy], [_r(x), _r(y)]]},
            {"id": f"exit{spec.id}", "kind": "exit", "direction": exit_dir, "from_node": dock, "to_node": outer,
             "control_points": [[_r(x), _r(y)], [ox, oy]]},
        ]
        doc["stations"].append({"id": spec.id, "pose": [_r(x), _r(y), _r(th)], "node": dock,
                                "name": spec.name or f"station {spec.id}"})
