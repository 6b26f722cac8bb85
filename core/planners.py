"""The three planners of the paper on a Plant: ``hybrid_astar``, ``roadmap`` (Algorithm 1,
Roadmap Hybrid A*) and ``waypoint`` (Algorithm 2, Waypoints Hybrid A*). See docs/planners.md.

Every returned path is one continuous (N, 4) pose array with labelled parts, checked at every
joint, against the vehicle's curvature limit and by the continuous collision checker (with the
request's obstacles) before it is returned. A failure names the leg that failed and why.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from .collision import CollisionChecker
from .errors import CorridorError, InputError, NoPathError, PlanTimeoutError, UnknownStationError
from .geometry import wrap_angle
from .hybrid_astar import HybridAStar, PlanStatus, SearchResult
from .part_geometry import PartGeometry, fixed_geometry, leg_geometry
from .path import Path, PathPart, concat_paths, joint_problems, motion_problems, validate_path
from .plant import Plant, Station, VehicleProfile
from .request import ALGORITHMS, Algorithm, Pose, RouteRequest, Target, route_request

__all__ = ["ALGORITHMS", "Algorithm", "LegRecord", "RouteRequest", "RouteResult", "plan_route", "route_request"]


class LegCache(Protocol):
    """What ``plan_route`` needs from a leg cache (the service shares legs between requests)."""

    def get(self, key: Any) -> SearchResult | None: ...

    def put(self, key: Any, value: SearchResult) -> None: ...


@dataclass
class LegRecord:
    """One Hybrid A* leg of a route."""

    label: str
    time_ms: float
    expansions: int
    status: PlanStatus
    cached: bool = False


@dataclass
class RouteResult:
    """The outcome of ``plan_route``. ``status`` is OK, NO_PATH or TIMEOUT (then ``error`` says
    why); ``route`` is the zone sequence used, ``waypoints`` the leg goals of Algorithm 2,
    ``checker`` the collision checker the path was validated with (including request obstacles)."""

    status: PlanStatus
    path: Path | None
    error: CorridorError | None
    algorithm: Algorithm
    vehicle: str
    phases: dict[str, float] = field(default_factory=dict)
    legs: list[LegRecord] = field(default_factory=list)
    route: list[str] = field(default_factory=list)
    waypoints: list[Pose] = field(default_factory=list)
    checker: CollisionChecker | None = None
    notes: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return self.status is PlanStatus.OK


# -- inputs ----------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Endpoint:
    """A resolved start or goal: a station (with its fixed exit/entry path) or a free pose."""

    pose: Pose
    station: Station | None = None

    @property
    def label(self) -> str:
        return f"station {self.station.id}" if self.station else "pose"


def resolve_endpoint(plant: Plant, target: Target, role: str) -> Endpoint:
    """The station a canonical station id names (UnknownStationError naming ``role``), or a pose."""
    if isinstance(target, str):
        try:
            st = plant.station(target)
        except UnknownStationError as exc:
            raise UnknownStationError(role, target, exc.message) from None
        return Endpoint(st.pose, st)
    return Endpoint(target)


# -- the planner context ---------------------------------------------------------------------------


@dataclass
class _Context:
    plant: Plant
    profile: VehicleProfile
    checker: CollisionChecker
    planner: HybridAStar
    digest: str
    deadline: float | None
    leg_cache: LegCache | None
    legs: list[LegRecord] = field(default_factory=list)
    ha_time: float = 0.0


@dataclass
class _LegFailedError(Exception):
    label: str
    result: SearchResult
    index: int


def _same_pose(a: Sequence[float], b: Sequence[float]) -> bool:
    return math.hypot(a[0] - b[0], a[1] - b[1]) < 1e-9 and abs(float(wrap_angle(a[2] - b[2]))) < 1e-9


def _run_leg(ctx: _Context, start: Pose, goal: Pose, tol: float, label: str, index: int) -> Path:
    """One Hybrid A* leg (or its cached result); raises _LegFailedError."""
    if _same_pose(start, goal):
        geometry = PartGeometry((float(start[0]), float(start[1]), float(start[2])))
        return Path(np.array([[start[0], start[1], start[2], 1.0]]), [PathPart("hybrid_astar", 0, 1, label, geometry)])
    key = ("leg", ctx.plant.version, ctx.profile.name, tuple(start), tuple(goal), float(tol), ctx.digest)
    t0 = time.perf_counter()
    result = ctx.leg_cache.get(key) if ctx.leg_cache is not None else None
    cached = result is not None
    if result is None and _past(ctx.deadline):  # no heuristic field for a request already late
        result = SearchResult(PlanStatus.TIMEOUT, None, 0, 0.0, "the request's deadline passed before this leg")
    if result is None:
        # With request obstacles the planner computes the field on its own (obstacle-aware)
        # lattice: a leg the obstacles cut off is then proven unreachable at once instead of
        # exhausting its time limit, and the search is guided around the obstacles.
        prof = ctx.profile
        heuristic = prof.obstacle_field(ctx.digest, ctx.planner, goal) if ctx.digest else prof.field(goal)
        result = ctx.planner.plan(
            start,
            goal,
            goal_heading_tolerance=tol,
            deadline=ctx.deadline,
            heuristic=heuristic,
            workspace=ctx.profile.workspace(),
        )
        if result.ok and ctx.leg_cache is not None:
            ctx.leg_cache.put(key, result)
    elapsed = time.perf_counter() - t0
    ctx.ha_time += elapsed
    ctx.legs.append(LegRecord(label, elapsed * 1000.0, 0 if cached else result.expansions, result.status, cached))
    if not result.ok or result.path is None:
        raise _LegFailedError(label, result, index)
    poses = result.path.poses.copy()
    return Path(poses, [PathPart("hybrid_astar", 0, len(poses), label, _leg_geometry(ctx, poses))])


def _leg_geometry(ctx: _Context, poses: np.ndarray):
    """The primitive sequence of a leg, recovered from its poses and the planner's primitive set."""
    lat = ctx.planner.lattice
    radius = ctx.profile.vehicle.min_turning_radius
    return leg_geometry(poses, radius, lat.prim_len, lat.prim_dth * radius, ctx.planner.params.path_spacing)


def _fixed(poses: np.ndarray, kind: str, label: str, segments: Sequence = ()) -> Path:
    geometry = fixed_geometry(segments, _pose_of(poses[0])) if segments else None
    return Path(poses.copy(), [PathPart(kind, 0, len(poses), label, geometry)])


def _pose_of(row: np.ndarray) -> Pose:
    return float(row[0]), float(row[1]), float(row[2])


# -- exit / entry ----------------------------------------------------------------------------------


def find_exit_path(ctx: _Context, ep: Endpoint, notes: list[str]) -> tuple[Path | None, Pose]:
    """FindExitPath: the station's fixed exit path and the detachment pose (none for a free pose,
    or when request obstacles block it: then Hybrid A* starts at the docking pose)."""
    st = ep.station
    if st is None or st.exit_poses is None:
        return None, ep.pose
    if ctx.digest and not ctx.checker.path_free(st.exit_poses):
        notes.append(f"exit path of station {st.id} is blocked; Hybrid A* leaves the dock")
        return None, ep.pose
    segments = [ctx.plant.segments[k] for k in st.exit]
    return _fixed(st.exit_poses, "exit", f"exit {st.id}", segments), st.detachment


def find_entry_path(ctx: _Context, ep: Endpoint, notes: list[str]) -> tuple[Path | None, Pose]:
    """FindEntryPath: the station's fixed (reverse) entry path and the attachment pose."""
    st = ep.station
    if st is None or st.entry_poses is None:
        return None, ep.pose
    if ctx.digest and not ctx.checker.path_free(st.entry_poses):
        notes.append(f"entry path of station {st.id} is blocked; Hybrid A* docks directly")
        return None, ep.pose
    segments = [ctx.plant.segments[k] for k in st.entry]
    return _fixed(st.entry_poses, "entry", f"entry {st.id}", segments), st.attachment


# -- the public entry point ------------------------------------------------------------------------


def plan_route(plant: Plant, request: RouteRequest, *, leg_cache: LegCache | None = None) -> RouteResult:
    """Plan ``request`` (see ``corridor.core.request``) on ``plant``.

    Bad input (unknown station or vehicle, a pose outside the map or in collision, roadmap on a
    plant without zones) raises a CorridorError; planning failures return a RouteResult whose
    ``error`` names the failed leg."""
    t_start = time.perf_counter()
    algorithm = request.algorithm
    phases: dict[str, float] = {}
    prof = plant.profile(request.vehicle)
    obstacles = request.obstacles
    digest = obstacles.digest
    if _past(request.deadline):
        return _deadline_passed(algorithm, prof.name, "before planning", t_start)
    checker, planner = prof.with_obstacles(digest, obstacles.circles, obstacles.polygons)
    if digest and _past(request.deadline):
        return _deadline_passed(algorithm, prof.name, "while the obstacle set was built", t_start)
    ctx = _Context(plant, prof, checker, planner, digest, request.deadline, leg_cache)
    s = resolve_endpoint(plant, request.start, "start")
    g = resolve_endpoint(plant, request.goal, "goal")
    checker.check_pose("start", s.pose)
    checker.check_pose("goal", g.pose)
    if algorithm is not Algorithm.HYBRID_ASTAR and not plant.has_zones:
        raise InputError(
            "algorithm",
            algorithm.value,
            "needs a plant with zones and corridor segments; this plant is a bare map: "
            "use --algorithm hybrid_astar (or give a plant file)",
        )
    phases["resolve"] = (time.perf_counter() - t_start) * 1000.0
    notes: list[str] = []
    result = RouteResult(
        PlanStatus.OK, None, None, algorithm, prof.name, phases, ctx.legs, checker=checker, notes=notes
    )
    try:
        if algorithm is Algorithm.HYBRID_ASTAR:
            pieces = [_run_leg(ctx, s.pose, g.pose, 0.0, "start>goal", 0)]
        else:
            pieces = _plan_zoned(ctx, s, g, algorithm, result, notes)
    except _LegFailedError as fail:
        return _failed(result, ctx, fail, t_start)
    except NoPathError as exc:
        result.status, result.error = PlanStatus.NO_PATH, exc
        phases["hybrid_astar"] = ctx.ha_time * 1000.0
        phases["total"] = (time.perf_counter() - t_start) * 1000.0
        return result
    t0 = time.perf_counter()
    problems = _piece_joints(pieces)
    path = concat_paths(pieces)
    phases["assemble"] = (time.perf_counter() - t0) * 1000.0
    t0 = time.perf_counter()
    max_step = _max_step(prof)
    problems += _validate(plant, path, checker, max_step, max_step * prof.vehicle.max_curvature * 1.05, bool(digest))
    phases["validate"] = (time.perf_counter() - t0) * 1000.0
    phases["hybrid_astar"] = ctx.ha_time * 1000.0
    phases["total"] = (time.perf_counter() - t_start) * 1000.0
    if problems:
        result.status = PlanStatus.NO_PATH
        why = "the assembled path failed validation: " + "; ".join(problems)
        result.error = NoPathError("path", algorithm.value, why)
        return result
    result.path = path
    return result


def _past(deadline: float | None) -> bool:
    return deadline is not None and time.perf_counter() >= deadline


def _deadline_passed(algorithm: Algorithm, vehicle: str, when: str, t_start: float) -> RouteResult:
    """A TIMEOUT result without planning: the request's deadline passed ``when``."""
    error = PlanTimeoutError("timeout", "expired", f"the request's deadline passed {when}")
    phases = {"total": (time.perf_counter() - t_start) * 1000.0}
    return RouteResult(PlanStatus.TIMEOUT, None, error, algorithm, vehicle, phases)


def _validate(
    plant: Plant, path: Path, checker: CollisionChecker, max_step: float, heading_tol: float, obstacles: bool
) -> list[str]:
    """Every problem of the assembled path. The fixed parts (exit, corridor, entry) of a plant that
    passed validation were swept with this very checker at load, so without request obstacles the
    continuous collision check covers the Hybrid A* legs and every joint (one pose either side);
    with obstacles, or on an unvalidated plant, it covers the whole path."""
    if obstacles or plant.problems or not plant.validated:
        return validate_path(path, checker, max_step, heading_tol)
    problems = motion_problems(path.poses, max_step, checker.vehicle.max_curvature)
    problems += joint_problems(path, max_step * (1.0 + 1e-6) + 1e-9, heading_tol)
    n = len(path.poses)
    for part in path.parts:
        if part.kind != "hybrid_astar":
            continue
        lo, hi = max(part.start - 1, 0), min(part.end + 1, n)
        hits = checker.path_collisions(path.poses[lo:hi])
        if len(hits):
            i = lo + int(hits[0])
            x, y, th = path.poses[i, :3]
            problems.append(f"collision at pose {i} ({x:.2f}, {y:.2f}, {th:.2f}) in leg {part.label!r}")
    return problems


def _piece_joints(pieces: list[Path], position_tol: float = 1e-6, heading_tol: float = 1e-6) -> list[str]:
    """Each piece must start exactly where the previous one ends (position and heading)."""
    problems = []
    for prev, nxt in zip(pieces, pieces[1:], strict=False):
        a, b = prev.poses[-1], nxt.poses[0]
        gap = math.hypot(b[0] - a[0], b[1] - a[1])
        turn = abs(float(wrap_angle(b[2] - a[2])))
        if gap > position_tol or turn > heading_tol:
            problems.append(
                f"joint {prev.parts[-1].label or prev.parts[-1].kind} -> {nxt.parts[0].label or nxt.parts[0].kind}: "
                f"gap {gap:.6f} m, heading jump {turn:.6f} rad"
            )
    return problems


def _max_step(prof: VehicleProfile) -> float:
    return max(prof.params.path_spacing, 0.05) * 1.5


def _failed(result: RouteResult, ctx: _Context, fail: _LegFailedError, t_start: float) -> RouteResult:
    res = fail.result
    status = res.status
    if status is PlanStatus.TIMEOUT:
        result.status = PlanStatus.TIMEOUT
        result.error = PlanTimeoutError("leg", fail.label, f"Hybrid A* leg {fail.label!r} timed out: {res.message}")
    else:
        result.status = PlanStatus.NO_PATH
        why = res.message or status.value
        result.error = NoPathError("leg", fail.label, f"Hybrid A* leg {fail.label!r} failed ({status}): {why}")
    result.phases["hybrid_astar"] = ctx.ha_time * 1000.0
    result.phases["total"] = (time.perf_counter() - t_start) * 1000.0
    return result


# -- Algorithms 1 and 2 ----------------------------------------------------------------------------


def _blocked_chains(ctx: _Context) -> set[tuple[str, str, str]]:
    if not ctx.digest:
        return set()
    return {key for key, chain in ctx.plant.chains.items() if not ctx.checker.path_free(chain.poses)}


def _zone_sequence(route: list[Any]) -> list[str]:
    return [node[0] if isinstance(node, tuple) else node for node in route]


def _plan_zoned(ctx: _Context, s: Endpoint, g: Endpoint, algorithm: Algorithm, result: RouteResult, notes: list[str]):
    plant = ctx.plant
    phases = result.phases
    t0 = time.perf_counter()
    exit_path, detach = find_exit_path(ctx, s, notes)
    entry_path, attach = find_entry_path(ctx, g, notes)
    if s.station is not None and exit_path is not None:
        start_area = s.station.start_area
    else:
        start_area = plant.area_of(detach[0], detach[1])
    if g.station is not None and entry_path is not None:
        goal_area = g.station.goal_area
    else:
        goal_area = plant.area_of(attach[0], attach[1])
    if start_area is None:
        raise InputError("start", s.station.id if s.station else s.pose, f"{s.label}: pose {detach} is in no zone")
    if goal_area is None:
        raise InputError("goal", g.station.id if g.station else g.pose, f"{g.label}: pose {attach} is in no zone")
    phases["area_lookup"] = (time.perf_counter() - t0) * 1000.0
    banned = _blocked_chains(ctx)
    if banned:
        notes.append(
            "corridor segments blocked by obstacles: " + ", ".join(f"{c} {a}>{b}" for c, a, b in sorted(banned))
        )
    attempts = 4 if ctx.digest else 1
    last_failure: _LegFailedError | None = None
    for _ in range(attempts):
        t0 = time.perf_counter()
        route = plant.route(start_area, goal_area, banned)
        replace_by_ha: set = set()
        if route is None and banned:
            route = plant.route(start_area, goal_area)
            if route is not None:
                replace_by_ha = {n for n in route if n in banned}
                notes.append(
                    "no route avoids the blocked corridors; Hybrid A* replaces "
                    + ", ".join(f"{c} {a}>{b}" for c, a, b in sorted(replace_by_ha))
                )
        phases["dijkstra"] = phases.get("dijkstra", 0.0) + (time.perf_counter() - t0) * 1000.0
        if route is None:
            if last_failure is not None:
                raise last_failure
            raise NoPathError(
                "goal",
                g.station.id if g.station else g.pose,
                f"zone {goal_area} cannot be reached from zone {start_area}",
            )
        result.route = _zone_sequence(route)
        try:
            if algorithm is Algorithm.ROADMAP:
                middle = _roadmap_middle(ctx, route, detach, attach, replace_by_ha)
            else:
                middle = _waypoint_middle(ctx, route, detach, attach, result)
        except _LegFailedError as fail:
            last_failure = fail
            culprit = _culprit_corridor(fail, route)
            if not ctx.digest or culprit is None:
                raise
            banned |= {key for key in plant.chains if key[0] == culprit}
            notes.append(f"leg {fail.label!r} failed; re-routing around corridor {culprit}")
            continue
        pieces = ([exit_path] if exit_path else []) + middle + ([entry_path] if entry_path else [])
        return pieces
    assert last_failure is not None
    raise last_failure


def _culprit_corridor(fail: _LegFailedError, route: list[Any]) -> str | None:
    """The corridor next to a failed leg (the one it enters or leaves), if known."""
    return getattr(fail, "corridors", None)


def _roadmap_middle(ctx: _Context, route: list[Any], detach: Pose, attach: Pose, replace_by_ha: set) -> list[Path]:
    """Algorithm 1: Hybrid A* from the detachment pose to the first corridor endpoint, corridor
    chains in order, Hybrid A* from each corridor's end to the next one's start, and from the
    last endpoint to the attachment pose. Same area: one leg detachment -> attachment."""
    pieces: list[Path] = []
    cursor, cursor_name = detach, "detachment"
    index = 0
    for node in route:
        if not isinstance(node, tuple) or node in replace_by_ha:
            continue
        chain = ctx.plant.chains[node]
        label = f"{cursor_name}>{chain.corridor}"
        pieces.append(_leg_or_fail(ctx, cursor, chain.start_pose, 0.0, label, index, chain.corridor))
        index += 1
        pieces.append(_fixed(chain.poses, "corridor", chain.label, [ctx.plant.segments[k] for k in chain.segments]))
        cursor, cursor_name = chain.end_pose, chain.corridor
    label = f"{cursor_name}>attachment"
    pieces.append(_leg_or_fail(ctx, cursor, attach, 0.0, label, index, None))
    return pieces


def _leg_or_fail(ctx, start, goal, tol, label, index, corridor) -> Path:
    try:
        return _run_leg(ctx, start, goal, tol, label, index)
    except _LegFailedError as fail:
        if corridor is not None:
            fail.corridors = corridor
        elif "attachment" in label and label.split(">")[0] in {k[0] for k in ctx.plant.chains}:
            fail.corridors = label.split(">")[0]
        raise


def _waypoint_middle(ctx: _Context, route: list[Any], detach: Pose, attach: Pose, result: RouteResult) -> list[Path]:
    """Algorithm 2: Hybrid A* chained through waypoints at the midpoints of the openings between
    consecutive zones (heading across the opening, into the next zone, within the plant's
    waypoint heading tolerance), ending exactly at the attachment pose."""
    zones = _zone_sequence(route)
    tol = ctx.plant.waypoint_heading_tolerance
    waypoints = [ctx.plant.waypoint(a, b) for a, b in zip(zones, zones[1:], strict=False)]
    result.waypoints = waypoints
    pieces: list[Path] = []
    cursor, cursor_name = detach, "detachment"
    for i, (wp, (a, b)) in enumerate(zip(waypoints, zip(zones, zones[1:], strict=False), strict=True)):
        label = f"{cursor_name}>waypoint {a}|{b}"
        corridor = b if ctx.plant.zones[b].kind == "corridor" else a if ctx.plant.zones[a].kind == "corridor" else None
        path = _leg_or_fail(ctx, cursor, wp, tol, label, i, corridor)
        pieces.append(path)
        cursor, cursor_name = _pose_of(path.poses[-1]), f"waypoint {a}|{b}"
    label = f"{cursor_name}>attachment"
    last_corridor = zones[-2] if len(zones) > 1 and ctx.plant.zones[zones[-2]].kind == "corridor" else None
    pieces.append(_leg_or_fail(ctx, cursor, attach, 0.0, label, len(waypoints), last_corridor))
    return pieces
