"""The reserved-request flow: a planned (or cached) path scheduled against the windows other
vehicles hold in the reservation store, and granted there (docs/traffic.md, *Service*).

A reserved plan's ``plan_id`` is ``<12 hex>@<x>,<y>,<theta>``: its goal pose, where the vehicle
stands afterwards; the vehicle's next reserved plan must start there (within ``START_REACH_M`` and
``START_REACH_RAD``), which any instance sharing the store can check."""

from __future__ import annotations

import logging
import math
import secrets
import time
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from corridor.core.geometry import wrap_angle
from corridor.core.timing import PartTiming
from corridor.core.traffic.cells import CellGrid
from corridor.core.traffic.schedule import TimedPlan, TrafficSettings, schedule, standing_windows, time_path
from corridor.core.traffic.windows import Blocked, Window
from corridor.service.reservations import (
    AlreadyGranted,
    GrantConflict,
    Receipt,
    ReservationStore,
    StaleGrant,
    open_store,
    path_digest,
    request_digest,
)
from corridor.service.reservations.embedded import EmbeddedStore

from ..codec import ServiceError
from ..outcome import PlanOutcome
from ..replies import error_reply
from .alternatives import AlternativesBook
from .prepared import PreparedPaths
from .pruning import body_points, first_stand, free_running_s, stand_blocked
from .timed import DriveWait, TimedFields

if TYPE_CHECKING:
    from corridor.schemas.wire import PathPart, PlanRequest

    from ..cache import CachedPlan
    from ..plan_query import PlanQuery
    from ..plant_backend import PlantBackend
    from ..settings import ServiceSettings

log = logging.getLogger("corridor.service")

#: How far (m, rad) a reserved plan's start may be from where its vehicle stands.
START_REACH_M, START_REACH_RAD = 0.5, 0.3
#: ``windows_on(..., after=OPEN_ENDED_AFTER)`` answers the open-ended windows only.
OPEN_ENDED_AFTER = 1e300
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
        #: the store is this process's alone (embedded): only this desk's grants add windows to it
        self._in_process = isinstance(self.store, EmbeddedStore)
        #: the vehicles holding windows in the in-process store (read once, then this desk's grants
        #: add to it); a vehicle not in it stands nowhere. None: unknown (or a shared store)
        self._holders: set[str] | None = None
        self.alternatives = AlternativesBook()  # zone-route alternatives per pair, planned in the background
        self.prepared = PreparedPaths()  # each path's departure-independent part of its schedule
        #: called with (vehicle, plan_id, poses' x y, their times) after each grant
        self.granted: Callable[[str, str, np.ndarray, np.ndarray], None] | None = None

    def grid(self, backend: PlantBackend) -> CellGrid:
        """The cell grid of the backend's plant version (made once per version)."""
        grid = self._grids.get(backend.version)
        if grid is None:
            grid = self._grids[backend.version] = CellGrid.of_plant(backend.plant, self.settings.cell)
        return grid

    def pose_cells(self, grid: CellGrid, profile, pose: np.ndarray) -> list[str]:
        """The cells a vehicle standing at ``pose`` holds (every plan from or to it holds them)."""
        return [w.resource for w in standing_windows(grid, profile, pose[:3], 0.0, "", self.settings)]

    def check_start(self, vehicle: str, start: np.ndarray, grid: CellGrid | None = None,
                    profile=None, held: dict[str, list[Window]] | None = None) -> str | None:
        """bad_request naming ``start`` unless the plan starts where ``vehicle`` stands (when it
        stands somewhere by a reserved plan). With the ``grid`` and ``profile`` (or ``held``, read
        already), the open-ended windows on the start pose's cells are asked first (a vehicle
        standing there holds them); only when none is the vehicle's are all vehicles' last windows
        read. Returns the plan id it stands by (None: nowhere)."""
        last = None
        if held is None and grid is not None and profile is not None:
            held = self.store.windows_on(self.plant, self.pose_cells(grid, profile, start), OPEN_ENDED_AFTER)
        if held is not None:
            last = next((w for ws in held.values() for w in ws if w.vehicle == vehicle), None)
        if last is None and (self._holders is None or vehicle in self._holders):
            held_by = self.store.vehicles(self.plant)
            last = held_by.get(vehicle)
            if self._in_process:
                self._holders = set(held_by)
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
                others: Callable[[bool], list[CachedPlan]] | None = None, deadline: float = math.inf,
                phases: dict[str, float] | None = None) -> tuple[TimedFields, CachedPlan]:
        """Schedule the cached plan ``entry`` for ``request.vehicle`` from ``depart_at`` and grant
        its windows (again, up to GRANT_ATTEMPTS times, when another instance granted in between).
        When it would wait, ``others(False)`` (the zone-route alternatives planned so far), when it
        is blocked on its way ``others(True)`` (planned now if need be) are scheduled too and the
        earliest arrival is granted. A start or goal another vehicle stands on (``ends_shut``) is
        ``blocked`` from the plain schedule alone; a path crossing a vehicle standing since before
        the departure (``pruning.first_stand`` on the store's open-ended windows; with the
        in-process store only, where that read costs no round trip) is Blocked without a schedule.
        Nothing is
        granted once ``deadline`` (``time.perf_counter``) has passed: ServiceError ``timeout``
        then. ``phases`` gets the milliseconds of ``traffic_schedule``, ``traffic_alternatives``
        and ``traffic_grant``. Returns the schedule and the
        plan granted. ServiceError: ``blocked`` naming the vehicle and resource, ``bad_request`` on
        ``start``."""
        vehicle = request.vehicle
        assert vehicle is not None
        phases = phases if phases is not None else {}
        t0 = time.perf_counter()
        first = candidate(entry)
        profile = backend.plant.profile(entry.reply.profile or entry.reply.vehicle)
        grid = self.grid(backend)
        key = request_digest(request)
        start_cells, goal_cells = (self.pose_cells(grid, profile, first[1][i]) for i in (0, -1))
        held = self.store.windows_on(self.plant, {*start_cells, *goal_cells}, OPEN_ENDED_AFTER)
        try:
            standing = self.check_start(vehicle, first[1][0], held={c: held.get(c, []) for c in start_cells})
        except ServiceError:  # it stands elsewhere: by this very request's earlier grant?
            replayed = self.replay(vehicle, key, entry, others)
            if replayed is None:
                raise
            return replayed
        shut = ends_shut(vehicle, held, start_cells, goal_cells, depart_at + self.settings.margin_s)

        def lookup(resources: Iterable[str], after: float) -> dict[str, list[Window]]:
            return self.store.windows_on(self.plant, resources, after, exclude_vehicle=vehicle)

        def timed_of(option: tuple[CachedPlan, np.ndarray, list]) -> TimedPlan:
            plan, poses, parts = option
            prepared = self.prepared.get(backend.version, plan, grid, profile, poses, parts, self.settings)
            return schedule(grid, profile, poses, parts, depart_at, vehicle, lookup, self.settings,
                            plan_id_for(poses[-1, :3]), prepared)

        points = body_points(profile, self.settings.margin_m)

        def in_the_way(option: tuple[CachedPlan, np.ndarray, list]) -> Window | None:
            """A vehicle standing in the path's way since before it departs (in-process store only:
            a shared store's read costs a round trip, and the schedule reads the windows anyway)."""
            if not self._in_process or len(points) == 0:
                return None
            plan, poses, _ = option
            body = self.prepared.body(backend.version, plan, grid, poses, points)
            assert isinstance(self.store, EmbeddedStore)
            held = self.store.open_ended(self.plant, body.name_set, exclude_vehicle=vehicle)
            return first_stand(body, held, depart_at + self.settings.margin_s)
        conflict: GrantConflict | None = None
        extra: list[tuple[CachedPlan, np.ndarray, list]] | None = None
        for _ in range(GRANT_ATTEMPTS):
            try:
                stand = None if shut else in_the_way(first)
                if stand is not None:  # Blocked on its way for certain: no need to schedule it
                    raise stand_blocked(vehicle, stand)
                best, timed = first, timed_of(first)
            except Blocked as blocked:
                if shut:  # every zone route shares the start and the goal: none gets through
                    spent = (time.perf_counter() - t0) * 1000.0
                    phases["traffic_schedule"] = phases.get("traffic_schedule", 0.0) + spent
                    raise blocked_error(vehicle, blocked) from None
                best, timed, failed = None, None, blocked  # an alternative may still get through
            if timed is None or timed.waits:
                if extra is None:  # blocked on its way: another route may pass, so they are planned now
                    now = timed is None and not at_an_end(failed)
                    t_plan = time.perf_counter()
                    extra = [candidate(e) for e in others(now)] if others is not None else []
                    planning = time.perf_counter() - t_plan
                    phases["traffic_alternatives"] = planning * 1000.0
                    t0 += planning  # traffic_schedule leaves the planning out
                for option in extra:
                    if timed is not None and depart_at + free_running_s(option[2]) - 1e-7 >= timed.arrive_at - 1e-6:
                        continue  # even without a wait it arrives no earlier
                    if in_the_way(option) is not None:
                        continue  # its schedule would be Blocked by a vehicle standing in its way
                    try:
                        other = timed_of(option)
                    except Blocked:
                        continue
                    if timed is None or other.arrive_at < timed.arrive_at - 1e-6:
                        best, timed = option, other
            if timed is None or best is None:
                phases["traffic_schedule"] = phases.get("traffic_schedule", 0.0) + (time.perf_counter() - t0) * 1000.0
                raise blocked_error(vehicle, failed)
            t1 = time.perf_counter()
            phases["traffic_schedule"] = phases.get("traffic_schedule", 0.0) + (t1 - t0) * 1000.0
            if t1 > deadline:
                raise ServiceError("timeout", "timeout", f"the request's deadline passed while scheduling vehicle "
                                   f"{vehicle!r}; nothing was reserved")
            chosen, poses, parts = best
            plan_id = timed.windows[0].plan_id if timed.windows else plan_id_for(poses[-1, :3])
            waits = drive_waits(timed, poses, parts)
            receipt = Receipt(key, plan_id, depart_at, tuple((w.drive_s, w.duration) for w in waits),
                              path_digest(chosen.reply.parts))
            try:
                if self._holders is not None:
                    self._holders.add(vehicle)
                self.store.grant(self.plant, vehicle, timed.windows, truncate_at=timed.depart_at, standing=standing,
                                 receipt=receipt)
            except AlreadyGranted as exc:  # granted by another instance meanwhile: its reply, again
                replayed = self.replayed(exc.receipt, entry, others)
                if replayed is None:
                    raise ServiceError("blocked", "vehicle", lost_path(vehicle, exc.receipt)) from None
                return replayed
            except StaleGrant as exc:
                raise ServiceError("bad_request", "start", f"vehicle {vehicle!r} left the stand this plan starts "
                                   f"from while it was scheduled ({exc}): ask again from where it stands") from None
            except GrantConflict as exc:
                conflict = exc
                log.info("traffic: grant of %s conflicted with vehicle %s on %s; rescheduling",
                         vehicle, exc.vehicle, exc.resource)
                t0 = time.perf_counter()
                continue
            finally:
                phases["traffic_grant"] = phases.get("traffic_grant", 0.0) + (time.perf_counter() - t1) * 1000.0
            if self.granted is not None:
                self.granted(vehicle, plan_id, poses[:, :2], timed.t)
            return TimedFields(depart_at, waits, reserved=True, plan_id=plan_id), chosen
        assert conflict is not None
        raise ServiceError("blocked", "vehicle", f"vehicle {vehicle!r}: every grant conflicted, last with vehicle "
                           f"{conflict.vehicle!r} on {conflict.resource}; retry")


    def replay(self, vehicle: str, key: str, entry: CachedPlan,
               others: Callable[[bool], list[CachedPlan]] | None) -> tuple[TimedFields, CachedPlan] | None:
        """The earlier grant of the request ``key`` (a re-sent request whose reply was lost) when
        the vehicle still stands by it: the same schedule on the same path; else None. A
        ServiceError ``blocked`` when it does but the path is not known here."""
        earlier = self.store.receipt(self.plant, vehicle)
        if earlier is None or earlier.request != key:
            return None
        held = self.store.vehicles(self.plant).get(vehicle)
        if held is None or not math.isinf(held.end) or held.plan_id != earlier.plan_id:
            return None
        replayed = self.replayed(earlier, entry, others)
        if replayed is None:
            raise ServiceError("blocked", "vehicle", lost_path(vehicle, earlier))
        return replayed

    @staticmethod
    def replayed(receipt: Receipt, entry: CachedPlan,
                 others: Callable[[bool], list[CachedPlan]] | None) -> tuple[TimedFields, CachedPlan] | None:
        """The timed fields of ``receipt`` on the plan it scheduled (``entry`` or one of the
        zone-route alternatives), None when none of them is that path."""
        options = [entry]
        if path_digest(entry.reply.parts) != receipt.path and others is not None:
            options = others(True)
        for option in options:
            if path_digest(option.reply.parts) == receipt.path:
                waits = tuple(DriveWait(a, b) for a, b in receipt.waits)
                return TimedFields(receipt.depart_at, waits, reserved=True, plan_id=receipt.plan_id), option
        return None


def lost_path(vehicle: str, receipt: Receipt) -> str:
    """The message of a re-sent request whose earlier grant stands but whose path is not known here."""
    return (f"vehicle {vehicle!r} holds plan {receipt.plan_id.partition('@')[0]}, granted for this same request "
            f"before (its reply was lost), on a path this instance does not hold: the vehicle stands at its goal "
            f"from then on; cancel it or plan on from there")


def candidate(entry: CachedPlan) -> tuple[CachedPlan, np.ndarray, list[tuple[str, int, int, PartTiming]]]:
    """A plan as the scheduler takes it: the plan, its planner poses (x, y, theta, gear), its parts."""
    reply = entry.reply
    poses = np.asarray(entry.path_poses, dtype=np.float64)
    if poses.ndim != 2 or poses.shape[1] < 4:  # a shared plan's poses carry no gear: the reply's columns do
        poses = np.column_stack([reply.path.x, reply.path.y, reply.path.theta, reply.path.gear]).astype(float)
    return entry, poses, schedule_parts(list(reply.parts))


def ends_shut(vehicle: str, held: dict[str, list[Window]], start_cells: list[str], goal_cells: list[str],
              since: float) -> bool:
    """Another vehicle holds the goal pose's cells open-ended (``held``: the open-ended windows on
    the start's and goal's cells), or has stood on the start pose's cells since before ``since``
    (the departure plus the time margin) with no plan to leave: no zone route can be scheduled
    then, since every one starts and ends on those cells."""
    def others(cells: list[str]) -> list[Window]:
        return [w for c in cells for w in held.get(c, ()) if w.vehicle != vehicle]

    return bool(others(goal_cells)) or any(w.start <= since for w in others(start_cells))


def at_an_end(blocked: Blocked) -> bool:
    """The block is at the plan's start or goal, which every zone route shares."""
    return "goal" in blocked.reason or "its start" in blocked.reason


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


def needs_reserving(pq: PlanQuery, outcome: PlanOutcome) -> bool:
    """``outcome`` is a plan of a reserved request that is not scheduled yet."""
    request = pq.request
    return request is not None and request.reserve and outcome.plan is not None and outcome.timed is None


def reserved_outcome(desk: TrafficDesk, pq: PlanQuery, outcome: PlanOutcome, backend: PlantBackend,
                     others: Callable[[bool], list[CachedPlan]] | None = None) -> PlanOutcome:
    """``outcome`` of a reserved request (``pq.request.reserve``) with its schedule granted (its
    plan the zone-route alternative ``others()`` gives when that arrives earlier), or the error
    outcome the schedule ended in (``timeout``, nothing granted, past the query's deadline); any
    other outcome as it is. The caller has claimed the query (no other reply can follow)."""
    if not needs_reserving(pq, outcome):
        return outcome
    request = pq.request
    assert request is not None and outcome.plan is not None
    depart_at = request.depart_at if request.depart_at is not None else pq.received_at
    phases: dict[str, float] = {}
    try:
        outcome.timed, outcome.plan = desk.reserve(request, outcome.plan, backend, depart_at, others,
                                                   pq.deadline, phases)
    except ServiceError as exc:
        failed = error_reply(exc.info(), pq.algorithm, backend.plant, vehicle=outcome.plan.reply.vehicle)
        outcome = PlanOutcome.failed(failed, outcome.queue_ms, outcome.plan_ms)
    outcome.service = {**(outcome.service or {}), **phases}
    return outcome
