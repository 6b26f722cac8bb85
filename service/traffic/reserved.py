"""The reserved-request flow: a planned (or cached) path scheduled against the windows other
vehicles hold in the reservation store, and granted there (docs/traffic.md, *Service*).

A reserved plan's ``plan_id`` is ``<12 hex>@<x>,<y>,<theta>``: its goal pose, where the vehicle
stands afterwards; the vehicle's next reserved plan must start there (within ``START_REACH_M`` and
``START_REACH_RAD``), which any instance sharing the store can check."""

from __future__ import annotations

import logging
import math
import secrets
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from corridor.core.geometry import wrap_angle
from corridor.core.timing import PartTiming
from corridor.core.traffic.cells import CellGrid
from corridor.core.traffic.schedule import TimedPlan, TrafficSettings, schedule, time_path
from corridor.core.traffic.windows import Blocked, Window
from corridor.service.reservations import GrantConflict, ReservationStore, StaleGrant, open_store

from ..codec import ServiceError
from ..outcome import PlanOutcome
from ..replies import error_reply
from .timed import DriveWait, TimedFields

if TYPE_CHECKING:
    from corridor.core.request import RouteRequest
    from corridor.schemas.wire import PathPart, PlanRequest

    from ..cache import CachedPlan
    from ..fleet_state import FleetStateHolder
    from ..plan_query import PlanQuery
    from ..plant_backend import PlantBackend
    from ..settings import ServiceSettings

log = logging.getLogger("corridor.service")

#: How far (m, rad) a reserved plan's start may be from where its vehicle stands.
START_REACH_M, START_REACH_RAD = 0.5, 0.3
#: Schedule-and-grant attempts when another instance granted in between (GrantConflict).
GRANT_ATTEMPTS = 4


def traffic_settings(settings: ServiceSettings) -> TrafficSettings:
    """The scheduler's settings of the service settings ``traffic_*``."""
    return TrafficSettings(cell=settings.traffic_cell, margin_m=settings.traffic_margin_m,
                           margin_s=settings.traffic_margin_s, horizon_s=settings.traffic_horizon_s)


def store_of(settings: ServiceSettings, plant: str) -> ReservationStore:
    """The reservation store the settings pick: ``reservations`` (a URL), else embedded, persisted
    in ``<state_dir>/reservations-<plant>.sqlite`` (in memory only without a state dir)."""
    path = None
    if settings.state_dir:
        Path(settings.state_dir).mkdir(parents=True, exist_ok=True)
        path = Path(settings.state_dir) / f"reservations-{plant}.sqlite"
    return open_store(settings.reservations, path)


def plan_id_for(goal: Iterable[float]) -> str:
    """A new plan id carrying the goal pose it ends at."""
    x, y, th = (float(v) for v in goal)
    return f"{secrets.token_hex(6)}@{x:.4f},{y:.4f},{th:.4f}"


def standing_pose(plan_id: str) -> tuple[float, float, float] | None:
    """The goal pose a plan id carries (None for an id without one)."""
    _, at, pose = plan_id.partition("@")
    try:
        x, y, th = (float(v) for v in pose.split(",")) if at else (math.nan,) * 3
    except ValueError:
        return None
    return (x, y, th) if math.isfinite(x) and math.isfinite(y) and math.isfinite(th) else None


def schedule_parts(parts: list[PathPart]) -> list[tuple[str, int, int, PartTiming]]:
    """The scheduler's parts of a reply's parts (indexing its planner poses)."""
    return [(p.kind, p.start, p.end, PartTiming(tuple((s.length, s.speed) for s in p.speeds), p.duration))
            for p in parts]


class TrafficDesk:
    """Reserved plans of one plant: the store, the traffic settings and the plant's cell grid."""

    def __init__(self, plant: str, settings: ServiceSettings, store: ReservationStore | None = None) -> None:
        self.plant = plant
        self.settings = traffic_settings(settings)
        self.store = store if store is not None else store_of(settings, plant)
        self._grids: dict[str, CellGrid] = {}
        #: called with (vehicle, plan_id, poses' x y, their times) after each grant
        self.granted: Callable[[str, str, np.ndarray, np.ndarray], None] | None = None

    def grid(self, backend: PlantBackend) -> CellGrid:
        """The cell grid of the backend's plant version (made once per version)."""
        grid = self._grids.get(backend.version)
        if grid is None:
            grid = self._grids[backend.version] = CellGrid.of_plant(backend.plant, self.settings.cell)
        return grid

    def check_start(self, vehicle: str, start: np.ndarray) -> str | None:
        """bad_request naming ``start`` unless the plan starts where ``vehicle`` stands (when it
        stands somewhere by a reserved plan). Returns the plan id it stands by (None: nowhere)."""
        last = self.store.vehicles(self.plant).get(vehicle)
        stands = standing_pose(last.plan_id) if last is not None and math.isinf(last.end) else None
        if stands is None:
            return last.plan_id if last is not None and math.isinf(last.end) else None
        far = math.hypot(start[0] - stands[0], start[1] - stands[1])
        turn = abs(float(wrap_angle(float(start[2]) - stands[2])))
        if far > START_REACH_M or turn > START_REACH_RAD:
            raise ServiceError(
                "bad_request", "start",
                f"start=({start[0]:.3f}, {start[1]:.3f}, {start[2]:.3f}): vehicle {vehicle!r} stands at "
                f"({stands[0]:.3f}, {stands[1]:.3f}, {stands[2]:.3f}) by its plan {last.plan_id.partition('@')[0]}; "
                f"a reserved plan starts there (within {START_REACH_M} m and {START_REACH_RAD} rad)",
            )
        return last.plan_id

    def reserve(self, request: PlanRequest, entry: CachedPlan, backend: PlantBackend, depart_at: float,
                others: Callable[[], list[CachedPlan]] | None = None) -> tuple[TimedFields, CachedPlan]:
        """Schedule the cached plan ``entry`` for ``request.vehicle`` from ``depart_at`` and grant
        its windows (again, up to GRANT_ATTEMPTS times, when another instance granted in between).
        When it would wait, ``others()`` (the zone-route alternatives) are scheduled too and the
        earliest arrival is granted. Returns the schedule and the plan granted. ServiceError:
        ``blocked`` naming the vehicle and resource, ``bad_request`` on ``start``."""
        vehicle = request.vehicle
        assert vehicle is not None
        first = candidate(entry)
        standing = self.check_start(vehicle, first[1][0])
        profile = backend.plant.profile(entry.reply.vehicle)
        grid = self.grid(backend)

        def lookup(resources: Iterable[str], after: float) -> dict[str, list[Window]]:
            return self.store.windows_on(self.plant, resources, after, exclude_vehicle=vehicle)

        def timed_of(option: tuple[CachedPlan, np.ndarray, list]) -> TimedPlan:
            _, poses, parts = option
            return schedule(grid, profile, poses, parts, depart_at, vehicle, lookup, self.settings,
                            plan_id_for(poses[-1, :3]))

        conflict: GrantConflict | None = None
        extra: list[tuple[CachedPlan, np.ndarray, list]] | None = None
        for _ in range(GRANT_ATTEMPTS):
            try:
                best, timed = first, timed_of(first)
            except Blocked as blocked:
                best, timed, failed = None, None, blocked  # an alternative may still get through
            if timed is None or timed.waits:
                if extra is None:
                    extra = [candidate(e) for e in others()] if others is not None else []
                for option in extra:
                    try:
                        other = timed_of(option)
                    except Blocked:
                        continue
                    if timed is None or other.arrive_at < timed.arrive_at - 1e-6:
                        best, timed = option, other
            if timed is None or best is None:
                raise blocked_error(vehicle, failed)
            try:
                self.store.grant(self.plant, vehicle, timed.windows, truncate_at=timed.depart_at, standing=standing)
            except StaleGrant as exc:
                raise ServiceError("bad_request", "start", f"vehicle {vehicle!r} left the stand this plan starts "
                                   f"from while it was scheduled ({exc}): ask again from where it stands") from None
            except GrantConflict as exc:
                conflict = exc
                log.info("traffic: grant of %s conflicted with vehicle %s on %s; rescheduling",
                         vehicle, exc.vehicle, exc.resource)
                continue
            chosen, poses, parts = best
            plan_id = timed.windows[0].plan_id if timed.windows else plan_id_for(poses[-1, :3])
            if self.granted is not None:
                self.granted(vehicle, plan_id, poses[:, :2], timed.t)
            return TimedFields(depart_at, drive_waits(timed, poses, parts), reserved=True, plan_id=plan_id), chosen
        assert conflict is not None
        raise ServiceError("blocked", "vehicle", f"vehicle {vehicle!r}: every grant conflicted, last with vehicle "
                           f"{conflict.vehicle!r} on {conflict.resource}; retry")


def candidate(entry: CachedPlan) -> tuple[CachedPlan, np.ndarray, list[tuple[str, int, int, PartTiming]]]:
    """A plan as the scheduler takes it: the plan, its planner poses (x, y, theta, gear), its parts."""
    reply = entry.reply
    poses = np.asarray(entry.path_poses, dtype=np.float64)
    if poses.ndim != 2 or poses.shape[1] < 4:  # a shared plan's poses carry no gear: the reply's columns do
        poses = np.column_stack([reply.path.x, reply.path.y, reply.path.theta, reply.path.gear]).astype(float)
    return entry, poses, schedule_parts(list(reply.parts))


def blocked_error(vehicle: str, blocked: Blocked) -> ServiceError:
    """The ``blocked`` error reply of a Blocked schedule."""
    field = "goal" if "goal" in blocked.reason else "depart_at"
    return ServiceError("blocked", field, f"vehicle {vehicle!r} is blocked by vehicle {blocked.vehicle!r} on "
                        f"{blocked.resource}: {blocked.reason}")


def drive_waits(timed: TimedPlan, poses: np.ndarray, parts: list[tuple[str, int, int, PartTiming]]
                ) -> tuple[DriveWait, ...]:
    """The timed plan's waits at the free-running drive times of their poses."""
    tau = time_path(poses, [(k, a, b) for k, a, b, _ in parts], [p[3] for p in parts], 0.0)
    return tuple(DriveWait(float(tau[w.index]), float(w.duration)) for w in timed.waits)


def reserved_outcome(desk: TrafficDesk, pq: PlanQuery, outcome: PlanOutcome, backend: PlantBackend,
                     others: Callable[[], list[CachedPlan]] | None = None) -> PlanOutcome:
    """``outcome`` of a reserved request (``pq.request.reserve``) with its schedule granted (its
    plan the zone-route alternative ``others()`` gives when that arrives earlier), or the error
    outcome the schedule ended in; any other outcome as it is."""
    request = pq.request
    if request is None or not request.reserve or outcome.plan is None or outcome.timed is not None:
        return outcome
    depart_at = request.depart_at if request.depart_at is not None else pq.received_at
    try:
        outcome.timed, outcome.plan = desk.reserve(request, outcome.plan, backend, depart_at, others)
    except ServiceError as exc:
        failed = error_reply(exc.info(), pq.algorithm, backend.plant, vehicle=outcome.plan.reply.vehicle)
        return PlanOutcome.failed(failed, outcome.queue_ms, outcome.plan_ms)
    return outcome


def alternative_plans(backend: PlantBackend, fleet: FleetStateHolder, route: RouteRequest | None,
                      count: int = 3) -> list[CachedPlan]:
    """The plans of ``route`` along the next ``count - 1`` shortest zone routes (under the fleet
    state, as any plan), for the scheduler to compare; none for ``hybrid_astar`` or a plant
    without zones. Never cached: only the plain plan is."""
    from corridor.core.errors import CorridorError
    from corridor.core.planners import plan_route
    from corridor.core.request import Algorithm

    from ..cache import CachedPlan  # noqa: F811 - at run time (the module's is for typing)
    from ..replies import reply_from_route

    plant = backend.plant
    if route is None or route.algorithm is Algorithm.HYBRID_ASTAR or not plant.has_zones:
        return []
    planned = fleet.planning(route, None).route
    found: list[CachedPlan] = []
    for rank in range(1, count):
        try:
            result = plan_route(plant, planned, route_rank=rank)
        except CorridorError:
            break
        if not result.ok or result.path is None:
            if result.error is not None and getattr(result.error, "field", None) == "route_rank":
                break
            continue
        reply = reply_from_route(result, plant)
        if reply.status == "ok":
            found.append(CachedPlan(reply, 0, result.path.poses))
    return found
