"""The plant model: grid, vehicle profiles, zones, topological and segment graphs, corridor
chains and stations, built once at load time (see docs/plant-file.md).

Graphs (networkx):
- ``topology``: undirected, zones as nodes, connections as edges (with the derived opening).
- ``segment_graph``: a MultiDiGraph over the numbered nodes, one edge per Bezier segment; two
  segments are joined when one's ``to_node`` is the other's ``from_node``.
- ``route_graph``: the directed graph Dijkstra runs on: areas (machine areas and corridors
  without fixed segments) plus one node per corridor *traversal* ``(corridor, from, to)`` that
  has a Bezier chain, so a corridor is only crossed in a direction it has a chain for.
"""

from __future__ import annotations

import hashlib
import json
import math
import threading
import time
from collections import OrderedDict
from collections.abc import Iterable
from dataclasses import dataclass, field, fields, replace
from pathlib import Path as FsPath
from typing import Any

import networkx as nx
import numpy as np
import yaml

from corridor.schemas.plant_file import PlantFile

from .bezier import Bezier
from .collision import CollisionChecker
from .errors import CorridorError, InputError, PlantError, UnknownStationError, UnknownVehicleError
from .grid_map import GridMap, load_ros_map
from .heuristic import HeuristicField
from .hybrid_astar import HybridAStar, SearchParams, SearchWorkspace
from .vehicle import Vehicle
from .zones import Opening, Zone, derive_opening, rect_ring

Pose = tuple[float, float, float]
OBSTACLE_SETS_KEPT = 4  # checkers/planners with request obstacles kept per profile
OBSTACLE_FIELDS_KEPT = 32  # heuristic fields on obstacle lattices kept per profile


def default_plant_path() -> FsPath:
    """The embedded default plant file (package data ``corridor.maps``)."""
    from importlib import resources

    return FsPath(str(resources.files("corridor.maps") / "default_plant.yaml"))


def _sid(value: Any) -> str:
    """Canonical id text: 13 and '13' name the same element."""
    return str(value)


# -- vehicle profiles ----------------------------------------------------------------------------


class VehicleProfile:
    """One vehicle of the plant: Vehicle, SearchParams, CollisionChecker, HybridAStar, a
    thread-local SearchWorkspace and a cache of heuristic fields keyed by goal pose."""

    def __init__(self, name: str, vehicle: Vehicle, params: SearchParams, grid: GridMap, heading_bins: int):
        self.name = name
        self.vehicle = vehicle
        self.params = params
        self.heading_bins = heading_bins
        self.checker = CollisionChecker(grid, vehicle)
        self.planner = HybridAStar(self.checker, params)
        self._local = threading.local()
        self._fields: dict[Pose, HeuristicField] = {}
        self._lock = threading.Lock()
        self._obstacle_sets: OrderedDict[str, tuple[CollisionChecker, HybridAStar]] = OrderedDict()
        self._obstacle_fields: OrderedDict[tuple, HeuristicField] = OrderedDict()

    def workspace(self) -> SearchWorkspace:
        """This thread's search workspace (created on first use)."""
        ws = getattr(self._local, "workspace", None)
        if ws is None:
            ws = self._local.workspace = SearchWorkspace()
        return ws

    def field(self, goal: Pose) -> HeuristicField:
        """The 2D heuristic field towards ``goal`` (computed once, then shared by all threads)."""
        key = (float(goal[0]), float(goal[1]), float(goal[2]))
        found = self._fields.get(key)
        if found is None:
            found = self.planner.heuristic_field(key)
            with self._lock:
                found = self._fields.setdefault(key, found)
        return found

    @property
    def field_count(self) -> int:
        return len(self._fields)

    def planner_with(self, checker: CollisionChecker) -> HybridAStar:
        """A planner on another checker (e.g. with request obstacles), same parameters."""
        return self.planner if checker is self.checker else HybridAStar(checker, self.params)

    def with_obstacles(self, digest: str, circles, polygons) -> tuple[CollisionChecker, HybridAStar]:
        """Checker and planner with request obstacles, kept for the last few obstacle sets (by
        digest) so repeated requests with the same obstacles skip rebuilding them."""
        if not digest:
            return self.checker, self.planner
        with self._lock:
            found = self._obstacle_sets.get(digest)
            if found is not None:
                self._obstacle_sets.move_to_end(digest)
                return found
        checker = self.checker.with_obstacles(circles, polygons)
        built = (checker, HybridAStar(checker, self.params))
        with self._lock:
            built = self._obstacle_sets.setdefault(digest, built)
            while len(self._obstacle_sets) > OBSTACLE_SETS_KEPT:
                self._obstacle_sets.popitem(last=False)
        return built

    def obstacle_field(self, digest: str, planner: HybridAStar, goal: Pose) -> HeuristicField:
        """The heuristic field towards ``goal`` on an obstacle planner's lattice (small LRU)."""
        key = (digest, float(goal[0]), float(goal[1]), float(goal[2]))
        with self._lock:
            found = self._obstacle_fields.get(key)
            if found is not None:
                self._obstacle_fields.move_to_end(key)
                return found
        found = planner.heuristic_field(key[1:])
        with self._lock:
            found = self._obstacle_fields.setdefault(key, found)
            while len(self._obstacle_fields) > OBSTACLE_FIELDS_KEPT:
                self._obstacle_fields.popitem(last=False)
        return found


# -- roadmap elements ----------------------------------------------------------------------------


@dataclass(frozen=True)
class Segment:
    """A fixed Bezier segment; ``direction`` +1 forward, -1 reverse (heading = tangent + pi)."""

    id: str
    kind: str
    direction: int
    from_node: int
    to_node: int
    curve: Bezier
    zone: str | None
    poses: np.ndarray = field(repr=False)

    @property
    def start_pose(self) -> Pose:
        return self.curve.start_pose()

    @property
    def end_pose(self) -> Pose:
        return self.curve.end_pose()


@dataclass(frozen=True)
class CorridorChain:
    """The Bezier chain through ``corridor`` from zone ``a`` to zone ``b``."""

    corridor: str
    a: str
    b: str
    segments: tuple[str, ...]
    poses: np.ndarray = field(repr=False)
    length: float = 0.0

    @property
    def key(self) -> tuple[str, str, str]:
        return (self.corridor, self.a, self.b)

    @property
    def start_pose(self) -> Pose:
        p = self.poses[0]
        return float(p[0]), float(p[1]), float(p[2])

    @property
    def end_pose(self) -> Pose:
        p = self.poses[-1]
        return float(p[0]), float(p[1]), float(p[2])

    @property
    def label(self) -> str:
        return f"{self.corridor} {self.a}>{self.b}"


@dataclass(frozen=True)
class Station:
    """A docking station. ``entry``/``exit`` are segment ids in driving order; ``attachment`` is
    where the entry path starts, ``detachment`` where the exit path ends (both = pose if none)."""

    id: str
    pose: Pose
    node: int | None
    name: str
    entry: tuple[str, ...]
    exit: tuple[str, ...]
    attachment: Pose
    detachment: Pose
    entry_poses: np.ndarray | None = field(default=None, repr=False)
    exit_poses: np.ndarray | None = field(default=None, repr=False)
    zone: str | None = None
    start_area: str | None = None  # zone of the detachment pose (even-odd rule)
    goal_area: str | None = None  # zone of the attachment pose


# -- the plant -----------------------------------------------------------------------------------


@dataclass
class Plant:
    """A loaded plant. Immutable after load except for the heuristic-field caches."""

    name: str
    path: FsPath | None
    version: str
    grid: GridMap
    profiles: dict[str, VehicleProfile]
    default_vehicle: str
    model: PlantFile | None = None
    zones: dict[str, Zone] = field(default_factory=dict)
    openings: dict[frozenset, Opening] = field(default_factory=dict)
    nodes: dict[int, tuple[float, float]] = field(default_factory=dict)
    segments: dict[str, Segment] = field(default_factory=dict)
    stations: dict[str, Station] = field(default_factory=dict)
    chains: dict[tuple[str, str, str], CorridorChain] = field(default_factory=dict)
    topology: nx.Graph = field(default_factory=nx.Graph)
    segment_graph: nx.MultiDiGraph = field(default_factory=nx.MultiDiGraph)
    route_graph: nx.DiGraph = field(default_factory=nx.DiGraph)
    waypoint_heading_tolerance: float = 0.35
    join_position_tolerance: float = 0.02
    join_heading_tolerance: float = 0.05
    curvature_margin: float = 1.0
    warnings: list[str] = field(default_factory=list)
    problems: list[str] = field(default_factory=list)
    load_time_s: float = 0.0
    validated: bool = False  # geometry validation ran at load (fixed segments swept by each checker)

    # -- lookups ---------------------------------------------------------------------------
    @property
    def has_zones(self) -> bool:
        return bool(self.zones)

    def profile(self, name: str | None = None) -> VehicleProfile:
        """The named vehicle profile (default profile when None)."""
        key = self.default_vehicle if name is None else str(name)
        try:
            return self.profiles[key]
        except KeyError:
            raise UnknownVehicleError(
                "vehicle", name, f"unknown vehicle profile; this plant has {sorted(self.profiles)}"
            ) from None

    def station(self, station_id: Any) -> Station:
        """The station with this id (13 and '13' are the same)."""
        try:
            return self.stations[_sid(station_id)]
        except KeyError:
            known = ", ".join(sorted(self.stations, key=_sort_key)) or "none"
            raise UnknownStationError("station", station_id, f"unknown station; known: {known}") from None

    def areas_at(self, x: float, y: float) -> list[str]:
        """Zones containing the point by the even-odd rule, machine areas first."""
        found = [z for z in self.zones.values() if z.contains(x, y)]
        found.sort(key=lambda z: z.kind != "machine_area")
        return [z.id for z in found]

    def area_of(self, x: float, y: float) -> str | None:
        """The zone of a point (even-odd rule), preferring machine areas where zones overlap."""
        found = self.areas_at(x, y)
        return found[0] if found else None

    def opening(self, a: str, b: str) -> Opening:
        return self.openings[frozenset((a, b))]

    def waypoint(self, a: str, b: str) -> Pose:
        """Algorithm 2's waypoint between consecutive zones a -> b: the midpoint of their free
        opening, heading across the opening into b."""
        op = self.opening(a, b)
        mid = op.midpoint
        return float(mid[0]), float(mid[1]), op.heading_into(b)

    # -- routing ---------------------------------------------------------------------------
    def route(self, start_area: str, goal_area: str, banned: Iterable[tuple[str, str, str]] = ()) -> list[Any] | None:
        """Dijkstra from ``start_area`` to ``goal_area`` on the route graph: a list of area ids
        and chain keys ``(corridor, from, to)``, or None when they are not connected. A start or
        goal inside a corridor that has chains enters the graph at that corridor's neighbours."""
        if start_area == goal_area:
            return [start_area]
        banned = set(banned)
        graph = self.route_graph
        extra = [z for z in (start_area, goal_area) if z not in graph]
        if extra:
            graph = graph.copy()
            for zid in extra:
                for nb in self.topology.neighbors(zid):
                    if frozenset((zid, nb)) not in self.openings:
                        continue
                    w = self._area_edge_weight(zid, nb)
                    if nb in self.route_graph:
                        if zid == start_area:
                            graph.add_edge(zid, nb, weight=w)
                        if zid == goal_area:
                            graph.add_edge(nb, zid, weight=w)
                    for key in self.chains:
                        if key[0] == nb and zid == start_area and key[1] == zid:
                            graph.add_edge(zid, key, weight=w)
                        if key[0] == nb and zid == goal_area and key[2] == zid:
                            graph.add_edge(key, zid, weight=w)

        def weight(u, v, data):
            if v in banned or u in banned:
                return None
            return data["weight"]

        try:
            return nx.dijkstra_path(graph, start_area, goal_area, weight=weight)
        except (nx.NetworkXNoPath, nx.NodeNotFound):
            return None

    def _area_edge_weight(self, a: str, b: str) -> float:
        op = self.openings.get(frozenset((a, b)))
        mid = op.midpoint if op is not None else 0.5 * (self.zones[a].centroid + self.zones[b].centroid)
        return float(np.hypot(*(self.zones[a].centroid - mid)) + np.hypot(*(mid - self.zones[b].centroid)))

    # -- warm-up ---------------------------------------------------------------------------
    def fixed_goals(self) -> list[Pose]:
        """Every fixed leg goal: station docking and attachment poses, corridor chain starts and
        waypoints (both directions of every opening)."""
        goals: list[Pose] = []
        for st in self.stations.values():
            goals += [st.pose, st.attachment]
        for chain in self.chains.values():
            goals.append(chain.start_pose)
        for key in self.openings:
            a, b = sorted(key)
            goals += [self.waypoint(a, b), self.waypoint(b, a)]
        seen: dict[Pose, None] = {}
        for g in goals:
            seen.setdefault((float(g[0]), float(g[1]), float(g[2])), None)
        return list(seen)

    def prepare(self, vehicles: Iterable[str] | None = None) -> dict[str, float]:
        """Precompute the heuristic fields of every fixed goal for the given (default: all)
        profiles, so the first requests pay no field cost. Returns seconds per profile."""
        out: dict[str, float] = {}
        goals = self.fixed_goals()
        for name in vehicles or list(self.profiles):
            prof = self.profile(name)
            t0 = time.perf_counter()
            for goal in goals:
                try:
                    prof.field(goal)
                except CorridorError:
                    continue
            out[prof.name] = time.perf_counter() - t0
        return out


def _sort_key(text: str) -> tuple[int, Any]:
    return (0, int(text)) if text.lstrip("-").isdigit() else (1, text)


# -- loading -------------------------------------------------------------------------------------


def read_plant_document(path: FsPath) -> dict:
    """Parse a plant file (YAML or JSON) into a dict; InputError when unreadable."""
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError("plant", str(path), "file not found") from None
    except OSError as exc:
        raise InputError("plant", str(path), f"cannot read: {exc.strerror}") from None
    try:
        data = json.loads(text) if path.suffix.lower() == ".json" else yaml.safe_load(text)
    except (yaml.YAMLError, json.JSONDecodeError) as exc:
        raise PlantError("plant", str(path), f"not valid YAML/JSON: {exc}".replace("\n", " ")) from None
    if not isinstance(data, dict):
        raise PlantError("plant", str(path), "must be a mapping at the top level")
    return data


def is_bare_map(data: dict) -> bool:
    """True for a ROS map_server YAML (has ``image``, no plant keys)."""
    return "image" in data and "zones" not in data and "vehicles" not in data


def parse_plant_model(data: dict, where: str) -> PlantFile:
    """Validate a plant document; PlantError listing every field problem."""
    import pydantic

    try:
        return PlantFile.model_validate(data)
    except pydantic.ValidationError as exc:
        problems = []
        for err in exc.errors():
            loc = _element_path(data, err["loc"])
            problems.append(f"{loc}: {err['msg']} (got {err.get('input')!r})")
        raise PlantError(
            "plant", where, f"{len(problems)} problem(s) in the plant file: {problems[0]}", problems
        ) from None


def _element_path(data: Any, loc: tuple) -> str:
    """'zones[3](id=C1).rect' style path naming the element where possible."""
    parts: list[str] = []
    node = data
    for item in loc:
        if isinstance(item, int) and isinstance(node, list):
            label = f"[{item}]"
            if 0 <= item < len(node) and isinstance(node[item], dict):
                ident = node[item].get("id", node[item].get("name"))
                if ident is not None:
                    label += f"(id={ident})"
                node = node[item]
            else:
                node = None
            parts.append(label)
        else:
            parts.append(("." if parts else "") + str(item))
            node = node.get(item) if isinstance(node, dict) else None
    return "".join(parts) or "(root)"


def file_version(paths: Iterable[FsPath]) -> str:
    """Hash of the bytes of the given files (plant file, map YAML, map image)."""
    h = hashlib.sha256()
    for p in paths:
        try:
            h.update(p.read_bytes())
        except OSError:
            h.update(str(p).encode())
    return h.hexdigest()[:16]


def _search_params(name: str, overrides: dict, heading_bins: int) -> SearchParams:
    known = {f.name for f in fields(SearchParams)}
    unknown = sorted(set(overrides) - known)
    if unknown:
        raise PlantError(
            f"vehicles({name}).search",
            unknown,
            f"unknown search parameter(s) {unknown}; known: {sorted(known)}",
        )
    params = replace(SearchParams(angle_quantization_bins=heading_bins), **overrides)
    try:
        return params.validated()
    except InputError as exc:
        raise PlantError(f"vehicles({name}).search.{exc.field}", exc.value, exc.message) from None


def build_profile(spec, grid: GridMap) -> VehicleProfile:
    """A VehicleProfile from a plant-file vehicle entry."""
    try:
        if spec.rectangle is not None:
            r = spec.rectangle
            vehicle = Vehicle.rectangle(
                r.length,
                r.width,
                r.rear_overhang,
                spec.min_turning_radius,
                allow_reverse=spec.allow_reverse,
                padding=spec.padding,
                name=spec.name,
            )
        else:
            vehicle = Vehicle(
                np.array(spec.footprint, dtype=float),
                spec.min_turning_radius,
                spec.allow_reverse,
                spec.padding,
                spec.name,
            )
    except InputError as exc:
        raise PlantError(f"vehicles({spec.name}).{exc.field}", exc.value, exc.message) from None
    params = _search_params(spec.name, dict(spec.search), spec.heading_bins)
    if not spec.allow_reverse:
        params = replace(params, allow_reverse=False)
    return VehicleProfile(spec.name, vehicle, params, grid, spec.heading_bins)


def load_plant(path: str | FsPath | None = None, *, validate: bool = True) -> Plant:
    """Load a plant file (default: the embedded default plant) and build everything once.

    With ``validate`` (the default) a plant with validation errors raises PlantError listing
    every problem; warnings are kept in ``plant.warnings``."""
    from .plant_validation import geometry_problems, structure_problems

    t0 = time.perf_counter()
    plant_path = FsPath(path) if path is not None else default_plant_path()
    data = read_plant_document(plant_path)
    if is_bare_map(data):
        raise PlantError(
            "plant",
            str(plant_path),
            "is a bare ROS map YAML, not a plant file; use plant_from_map() with a footprint and turning radius",
        )
    model = parse_plant_model(data, str(plant_path))
    problems = structure_problems(model)
    if problems:
        raise PlantError("plant", str(plant_path), f"{len(problems)} problem(s): {problems[0]}", problems)
    map_path = (plant_path.parent / model.map).resolve()
    grid = load_ros_map(map_path, unknown_is_obstacle=model.unknown_is_obstacle)
    image_path = _map_image_path(map_path)
    version = file_version([plant_path, map_path] + ([image_path] if image_path else []))
    profiles = {v.name: build_profile(v, grid) for v in model.vehicles}
    plant = Plant(
        name=model.name,
        path=plant_path.resolve(),
        version=version,
        grid=grid,
        profiles=profiles,
        default_vehicle=model.default_vehicle or model.vehicles[0].name,
        model=model,
        waypoint_heading_tolerance=model.planning.waypoint_heading_tolerance,
        join_position_tolerance=model.planning.join_position_tolerance,
        join_heading_tolerance=model.planning.join_heading_tolerance,
        curvature_margin=model.planning.curvature_margin,
    )
    _build_roadmap(plant, model)
    errors, warnings = geometry_problems(plant)
    plant.problems, plant.warnings = plant.problems + errors, plant.warnings + warnings
    plant.validated = True
    if validate and plant.problems:
        raise PlantError(
            "plant", str(plant_path), f"{len(plant.problems)} problem(s): {plant.problems[0]}", plant.problems
        )
    plant.load_time_s = time.perf_counter() - t0
    return plant


def _map_image_path(map_yaml: FsPath) -> FsPath | None:
    try:
        meta = yaml.safe_load(map_yaml.read_text(encoding="utf-8"))
        return (map_yaml.parent / str(meta["image"])).resolve()
    except Exception:  # noqa: BLE001 - the map loader reports map problems itself
        return None


def plant_from_map(
    map_yaml: str | FsPath,
    footprint,
    min_turning_radius: float,
    *,
    name: str | None = None,
    allow_reverse: bool = True,
    search: dict | None = None,
) -> Plant:
    """A plant without zones from a bare ROS map and a vehicle: only ``hybrid_astar`` plans on it."""
    map_path = FsPath(map_yaml).resolve()
    grid = load_ros_map(map_path)
    vehicle = Vehicle(np.asarray(footprint, dtype=float), min_turning_radius, allow_reverse, 0.0, "vehicle")
    params = _search_params("vehicle", dict(search or {}), 72)
    prof = VehicleProfile("vehicle", vehicle, params, grid, 72)
    image_path = _map_image_path(map_path)
    version = file_version([map_path] + ([image_path] if image_path else []))
    return Plant(
        name=name or map_path.stem,
        path=map_path,
        version=version,
        grid=grid,
        profiles={"vehicle": prof},
        default_vehicle="vehicle",
    )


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


def _build_roadmap(plant: Plant, model: PlantFile) -> None:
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


def _concat_poses(segs: list[Segment]) -> np.ndarray:
    chunks = []
    for i, seg in enumerate(segs):
        poses = seg.poses.copy()
        if i + 1 < len(segs):
            poses[-1, 3] = segs[i + 1].direction
        chunks.append(poses if i == 0 else poses[1:])
    return np.vstack(chunks)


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
            _concat_poses(entry) if entry else None,
            _concat_poses(exit_) if exit_ else None,
            zone,
            plant.area_of(detachment[0], detachment[1]),
            plant.area_of(attachment[0], attachment[1]),
        )


def _build_chains(plant: Plant) -> None:
    by_zone: dict[str, list[Segment]] = {}
    for seg in plant.segments.values():
        if seg.kind == "corridor" and seg.zone is not None:
            by_zone.setdefault(seg.zone, []).append(seg)
    for cid, segs in by_zone.items():
        if cid not in plant.zones:
            continue
        sub = nx.MultiDiGraph()
        for s in segs:
            sub.add_edge(s.from_node, s.to_node, key=s.id)
        starts = [n for n in sub.nodes if sub.in_degree(n) == 0]
        if not starts and segs:
            plant.problems.append(f"corridor {cid}: its segments form a loop with no start")
        neighbours = list(plant.topology.neighbors(cid))
        for n0 in starts:
            chain: list[Segment] = []
            node, ok = n0, True
            while sub.out_degree(node) > 0:
                edges = list(sub.out_edges(node, keys=True))
                if len(edges) > 1:
                    plant.problems.append(f"corridor {cid}: segments {[k for _, _, k in edges]} branch at node {node}")
                    ok = False
                    break
                seg = plant.segments[edges[0][2]]
                chain.append(seg)
                node = seg.to_node
                if len(chain) > len(segs):
                    ok = False
                    break
            if not ok or not chain:
                continue
            a = _nearest_opening(plant, cid, neighbours, chain[0].curve.control_points[0])
            b = _nearest_opening(plant, cid, neighbours, chain[-1].curve.control_points[-1])
            ids = [s.id for s in chain]
            if a is None or b is None:
                plant.problems.append(f"corridor {cid}: chain {ids} has no connected zone with an opening")
                continue
            if a == b:
                plant.problems.append(f"corridor {cid}: chain {ids} starts and ends at the opening to {a}")
                continue
            poses = _concat_poses(chain)
            length = float(sum(s.curve.length for s in chain))
            key = (cid, a, b)
            if key in plant.chains:
                plant.warnings.append(f"corridor {cid}: two chains {a}>{b}; keeping the shorter")
                if plant.chains[key].length <= length:
                    continue
            plant.chains[key] = CorridorChain(cid, a, b, tuple(ids), poses, length)


def _nearest_opening(plant: Plant, cid: str, neighbours: list[str], point: np.ndarray) -> str | None:
    best, best_d = None, math.inf
    for nb in neighbours:
        op = plant.openings.get(frozenset((cid, nb)))
        if op is None:
            continue
        d = _point_segment_distance(point, op.p0, op.p1)
        if d < best_d:
            best, best_d = nb, d
    return best


def _point_segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    ab = b - a
    t = float(np.clip(np.dot(p - a, ab) / max(float(np.dot(ab, ab)), 1e-18), 0.0, 1.0))
    return float(np.hypot(*(p - (a + t * ab))))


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
            w = plant._area_edge_weight(a, b)
            g.add_edge(a, b, weight=w)
            g.add_edge(b, a, weight=w)
    for key, chain in plant.chains.items():
        cid, a, b = key
        g.add_node(key, kind="chain")
        start, end = np.array(chain.start_pose[:2]), np.array(chain.end_pose[:2])
        if a in g:
            g.add_edge(a, key, weight=float(np.hypot(*(plant.zones[a].centroid - start))))
        if b in g:
            g.add_edge(key, b, weight=chain.length + float(np.hypot(*(end - plant.zones[b].centroid))))
        # corridor joined directly to another chained corridor
        for other_key, other in plant.chains.items():
            if other_key[0] == b and other_key[1] == cid:
                gap = float(np.hypot(*(np.array(other.start_pose[:2]) - end)))
                g.add_edge(key, other_key, weight=chain.length + gap)
