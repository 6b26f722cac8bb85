"""The traffic scheduler (docs/traffic.md): a path's timed poses with waits at wait points, so that
its cell windows are disjoint from every window other vehicles were granted; SIPP over the chain of
wait points, backtracking when the stand at the next point is cut short."""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..timing import PartTiming
from .cells import CellGrid, Samples, cell_spans, convex_hull, merge_sorted, sample_poses
from .timeline import time_path, wait_points
from .windows import Blocked, Window

__all__ = ["Blocked", "PreparedPath", "TimedPlan", "TrafficSettings", "Wait", "Window", "WindowLookup", "prepare",
           "schedule", "time_path"]

#: resources, after -> other vehicles' windows on them ending after ``after``, sorted by start.
WindowLookup = Callable[[Iterable[str], float], Mapping[str, Sequence[Window]]]

#: A part: (kind, start, end, its PartTiming or its duration in s).
Part = tuple[str, int, int, "float | PartTiming"]

#: Times are pushed this far (s) past a conflicting window's edge.
EPS = 1e-6

#: Shorter waits (s) are not reported (their pose still leaves at the pushed time).
MIN_WAIT = 1e-3


@dataclass(frozen=True)
class TrafficSettings:
    """Cell size (m), footprint inflation (m), time margin on each window (s), scheduling horizon (s)."""

    cell: float = 0.5
    margin_m: float = 0.10
    margin_s: float = 1.0
    horizon_s: float = 600.0

    def __post_init__(self) -> None:
        for name in ("cell", "margin_m", "margin_s", "horizon_s"):
            value = getattr(self, name)
            positive = name in ("cell", "horizon_s")
            number = isinstance(value, int | float) and math.isfinite(value)
            if not (number and (value > 0 if positive else value >= 0)):
                raise InputError(f"traffic_{name}", value, f"must be a {'positive' if positive else 'non-negative'} "
                                 "finite number")


@dataclass(frozen=True)
class Wait:
    """The vehicle stands at pose ``index`` (x, y, theta) from ``start`` for ``duration`` s."""

    index: int
    x: float
    y: float
    theta: float
    start: float
    duration: float


@dataclass(frozen=True)
class TimedPlan:
    """Times per pose (a wait pose's time is its departure), the waits, departure (the first pose's
    time) and arrival, the merged windows to grant, and each part's start and end times."""

    t: np.ndarray
    waits: tuple[Wait, ...]
    depart_at: float
    arrive_at: float
    windows: tuple[Window, ...]
    part_start_t: tuple[float, ...]
    part_end_t: tuple[float, ...]


def footprint_polygon(footprint) -> np.ndarray:
    """The vehicle-frame polygon of a ``VehicleProfile``, a ``Vehicle`` or an (M, 2) array (padded
    collision polygon where there is one)."""
    vehicle = getattr(footprint, "vehicle", footprint)
    return np.asarray(getattr(vehicle, "collision_polygon", vehicle), dtype=np.float64)


class _Others:
    """Other vehicles' windows on the plan's cells, flat and grouped by cell key (``keys``,
    ``offsets`` into ``starts``, ``ends``, ``wins``)."""

    def __init__(self, cells: list[int], names: list[str], lookup: WindowLookup, after: float, vehicle: str):
        found = lookup(names, after)
        with_rows, offsets, wins = [], [0], []
        for key, resource in zip(cells, names, strict=True):
            rows = found.get(resource)
            if rows:
                rows = [w for w in rows if w.vehicle != vehicle]
                if rows:
                    with_rows.append(key)
                    wins += rows
                    offsets.append(len(wins))
        self.keys = np.array(with_rows, dtype=np.int64)
        self.offsets = np.array(offsets, dtype=np.int64)
        self.starts = np.array([w.start for w in wins], dtype=np.float64)
        self.ends = np.array([w.end for w in wins], dtype=np.float64)
        self.wins = wins

    def rows_of(self, keys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Indices of the windows on ``keys``, and for each the position of its key in ``keys``."""
        if len(self.keys) == 0 or len(keys) == 0:
            return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
        pos = np.minimum(np.searchsorted(self.keys, keys), len(self.keys) - 1)
        hit = self.keys[pos] == keys
        which = np.flatnonzero(hit)
        first, last = self.offsets[pos[which]], self.offsets[pos[which] + 1]
        counts = last - first
        owner = np.repeat(which, counts)
        base = np.repeat(first - np.r_[0, np.cumsum(counts)[:-1]], counts)
        return base + np.arange(int(counts.sum())), owner

    def forbidden(self, keys: np.ndarray, lo: np.ndarray, hi: np.ndarray, m: float):
        """Departure times d for which some cell's piece [d + lo - m, d + hi + m] meets another
        window: closed intervals (start, end, window index) sorted by start."""
        rows, owner = self.rows_of(keys)
        s = self.starts[rows] - hi[owner] - m
        e = self.ends[rows] - lo[owner] + m
        order = np.argsort(s, kind="stable")
        return s[order], e[order], rows[order]

    def windows_on(self, keys: Iterable[int]) -> tuple[np.ndarray, np.ndarray, list[Window]]:
        """All windows on these cells."""
        rows, _ = self.rows_of(np.unique(np.asarray(list(keys), dtype=np.int64)))
        return self.starts[rows], self.ends[rows], [self.wins[i] for i in rows.tolist()]


def _earliest(forbid, lb: float, wins: list[Window]) -> tuple[float, Window | None]:
    """The earliest d >= lb outside every forbidden interval (sorted by start; each one met pushes
    d past its end), and the window that pushed it last."""
    s, e, who = forbid
    if len(s) == 0:
        return lb, None
    reach = np.maximum.accumulate(e) + EPS
    before = np.maximum(lb, np.r_[-np.inf, reach[:-1]])  # d before interval i
    free = np.flatnonzero(s > before)
    stop = int(free[0]) if len(free) else len(s)
    if stop == 0 or reach[stop - 1] <= lb:
        return lb, None
    pushed = int(np.argmax(e[:stop]))
    return float(reach[stop - 1]), wins[int(who[pushed])]


@dataclass
class _Segment:
    first: int
    last: int
    duration: float
    keys: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    stand: np.ndarray  # cells of the stand at ``first``


def _segments(tau: np.ndarray, waits: list[int], samples: Samples, k: np.ndarray, prev: np.ndarray, nxt: np.ndarray,
              keys: np.ndarray) -> list[_Segment]:
    """The stretches between consecutive wait points: each cell's piece relative to the departure
    from the first point, and the cells of the stand there (its sample and the one before)."""
    out = []
    order = np.argsort(k, kind="stable")
    k, prev, nxt, keys = k[order], prev[order], nxt[order], keys[order]
    for a, b in zip(waits, waits[1:], strict=False):
        lo_row, hi_row = np.searchsorted(k, a, "left"), np.searchsorted(k, b, "right")
        lo = tau[np.maximum(prev[lo_row:hi_row], a)] - tau[a]
        hi = tau[np.minimum(nxt[lo_row:hi_row], b)] - tau[a]
        cells, lo, hi = cell_spans(keys[lo_row:hi_row], lo, hi)
        before = int(samples.prev[np.searchsorted(samples.index, a)])
        rows = slice(np.searchsorted(k, before, "left"), np.searchsorted(k, a, "right"))
        stand = np.unique(keys[rows])
        out.append(_Segment(a, b, float(tau[b] - tau[a]), cells, lo, hi, stand))
    return out


def schedule(
    plant_geometry: CellGrid,
    footprint,
    poses: np.ndarray,
    parts: Sequence[Part],
    depart_at: float,
    vehicle: str,
    lookup: WindowLookup,
    settings: TrafficSettings,
    plan_id: str = "",
    prepared: PreparedPath | None = None,
) -> TimedPlan:
    """The earliest timed plan of ``poses`` (parts ``(kind, start, end, PartTiming or duration)``)
    leaving no earlier than ``depart_at`` whose windows meet no other vehicle's (``lookup``);
    raises ``Blocked`` when the goal is held open-ended or nothing fits within the horizon.
    ``prepared``: this path's ``prepare`` (same grid, footprint and settings), reused when given."""
    path = prepared if prepared is not None else prepare(plant_geometry, footprint, poses, parts, settings)
    m = settings.margin_s
    others = _Others(path.cells, path.names, lookup, depart_at - m, vehicle)
    _goal_not_held(plant_geometry, others, path.goal_keys, vehicle)
    forbid = [others.forbidden(sg.keys, sg.lo, sg.hi, m) for sg in path.segs]
    depart, arrive = _sipp(plant_geometry, path.segs, forbid, others, path.goal_keys, depart_at, settings, vehicle)
    return _timed_plan(plant_geometry, path.poses, path.bounds, path.tau, path.segs, depart, arrive, path.goal_keys,
                       depart_at, settings, vehicle, plan_id)


@dataclass(frozen=True)
class PreparedPath:
    """What ``schedule`` derives from a path alone (no windows, no departure time): poses, part
    bounds, free-running pose times, the stretches between wait points with their cells, and the
    path's cells (keys and resource names) and goal cells."""

    poses: np.ndarray
    bounds: list[tuple[str, int, int]]
    tau: np.ndarray
    segs: list[_Segment]
    cells: list[int]
    names: list[str]
    goal_keys: np.ndarray


def prepare(plant_geometry: CellGrid, footprint, poses: np.ndarray, parts: Sequence[Part],
            settings: TrafficSettings) -> PreparedPath:
    """The departure-independent part of ``schedule`` for one path, to schedule it repeatedly."""
    poses = np.asarray(poses, dtype=np.float64)
    n = len(poses)
    if n == 0:
        raise InputError("poses", "[]", "the path to schedule is empty")
    bounds = [(kind, int(a), int(b)) for kind, a, b, _ in parts]
    tau = time_path(poses, bounds, [p[3] for p in parts], 0.0)
    waits = wait_points(bounds, n)
    polygon = footprint_polygon(footprint)
    samples = sample_poses(poses, convex_hull(polygon), settings.margin_m, waits)
    k, prev, nxt, keys = plant_geometry.touched(poses, polygon, samples)
    cells = np.unique(keys).tolist()
    name, known = plant_geometry.name, plant_geometry.names_known()
    names = [known.get(c) or name(c) for c in cells]
    goal_keys = np.unique(keys[k == n - 1])
    segs = _segments(tau, waits, samples, k, prev, nxt, keys)
    return PreparedPath(poses, bounds, tau, segs, cells, names, goal_keys)


def _goal_not_held(grid: CellGrid, others: _Others, goal_keys: np.ndarray, vehicle: str) -> None:
    _, ends, wins = others.windows_on(goal_keys.tolist())
    for end, w in zip(ends.tolist(), wins, strict=True):
        if math.isinf(end):
            raise Blocked(w.vehicle, w.resource, f"the goal of vehicle {vehicle!r} is held open-ended by vehicle "
                          f"{w.vehicle!r} (standing there with no plan to leave)")


def _sipp(grid, segs, forbid, others: _Others, goal_keys, depart_at: float, settings: TrafficSettings,
          vehicle: str) -> tuple[list[float], list[float]]:
    """Departure and arrival per wait point: earliest departures, backtracking one wait point
    whenever the stand at a point is cut short by another window."""
    m = settings.margin_s
    count = len(segs)
    lb = [depart_at] * (count + 1)
    arrive = [depart_at] * (count + 1)
    depart = [depart_at] * (count + 1)
    s = 0
    offsets = np.concatenate(([0.0], np.cumsum([sg.duration for sg in segs])))
    limits = depart_at + offsets + settings.horizon_s  # the waits add up to at most the horizon
    stand_rows = [others.windows_on(sg.stand.tolist()) for sg in segs]
    goal_rows = others.windows_on(goal_keys.tolist())
    last: Window | None = None  # the window that last pushed a lower bound
    while s <= count:
        if s == count:  # the goal stand: from arrival, open-ended
            starts, ends, wins = goal_rows
            late = ends >= arrive[s] - m
            if not late.any():
                break
            i = int(np.argmax(np.where(late, ends, -np.inf)))
            if s == 0:  # a path of one pose: nowhere to wait before the stand
                w = wins[i]
                raise Blocked(w.vehicle, w.resource, f"vehicle {vehicle!r} cannot stand at its goal: vehicle "
                              f"{w.vehicle!r} holds {w.resource} until {w.end:.3f} s")
            need = float(ends[i]) + m + EPS
            lb[s - 1] = max(lb[s - 1], need - segs[s - 1].duration)
            s -= 1
            last = wins[i]
            _check_horizon(lb[s], limits[s], last, vehicle, settings)
            continue
        d, pusher = _earliest(forbid[s], max(arrive[s], lb[s]), others.wins)
        last = pusher or last
        _check_horizon(d, limits[s], last, vehicle, settings)
        starts, ends, wins = stand_rows[s]
        cut = (ends >= arrive[s] - (m if s else 0.0)) & (starts <= d + m)  # the start stand begins at depart_at
        if cut.any():
            i = int(np.argmax(np.where(cut, ends, -np.inf)))
            w = wins[i]
            if s == 0 or math.isinf(ends[i]):
                where = "its start" if s == 0 else f"its wait point at pose {segs[s].first}"
                raise Blocked(w.vehicle, w.resource, f"vehicle {vehicle!r} cannot stand at {where}: vehicle "
                              f"{w.vehicle!r} holds {w.resource} from {w.start:.3f} s")
            lb[s - 1] = max(lb[s - 1], float(ends[i]) + m + EPS - segs[s - 1].duration)
            s -= 1
            last = w
            continue
        depart[s] = d
        arrive[s + 1] = d + segs[s].duration
        s += 1
    return depart, arrive


def _check_horizon(d: float, limit: float, pusher: Window | None, vehicle: str, settings: TrafficSettings) -> None:
    if d <= limit:
        return
    holder, resource = (pusher.vehicle, pusher.resource) if pusher is not None else ("", "")
    if pusher is not None and math.isinf(pusher.end):
        reason = f"vehicle {holder!r} stands on {resource} with no plan to leave, in the way of vehicle {vehicle!r}"
    else:
        reason = (f"no schedule for vehicle {vehicle!r} within the horizon of {settings.horizon_s:g} s of waiting "
                  f"(last held up by vehicle {holder!r} on {resource})")
    raise Blocked(holder, resource, reason)


def _timed_plan(grid: CellGrid, poses, bounds, tau, segs, depart, arrive, goal_keys, depart_at: float,
                settings: TrafficSettings, vehicle: str, plan_id: str) -> TimedPlan:
    m = settings.margin_s
    n = len(poses)
    t = np.empty(n)
    t[0] = depart[0]
    arrival_at: dict[int, float] = {}
    keys, lo, hi = [], [], []
    waits: list[Wait] = []
    for s, sg in enumerate(segs):
        t[sg.first + 1: sg.last + 1] = depart[s] + tau[sg.first + 1: sg.last + 1] - tau[sg.first]
        t[sg.first] = depart[s]
        arrival_at[sg.first] = arrive[s]
        if depart[s] > arrive[s] + MIN_WAIT:
            x, y, th = poses[sg.first, :3].tolist()
            waits.append(Wait(sg.first, x, y, th, arrive[s], depart[s] - arrive[s]))
        keys += [sg.keys, sg.stand]
        lo += [depart[s] + sg.lo - m, np.full(len(sg.stand), arrive[s] if s == 0 else arrive[s] - m)]
        hi += [depart[s] + sg.hi + m, np.full(len(sg.stand), depart[s] + m)]
    arrive_at = arrive[len(segs)] if segs else depart_at
    if not segs:
        t[:] = depart_at
    keys.append(goal_keys)
    lo.append(np.full(len(goal_keys), arrive_at - m))
    hi.append(np.full(len(goal_keys), math.inf))
    all_keys = np.concatenate(keys).astype(np.int64)
    all_lo = np.maximum(np.concatenate(lo), depart_at)
    all_hi = np.concatenate(hi)
    order = np.lexsort((all_lo, all_keys))
    mk, ms, me = merge_sorted(all_keys[order], all_lo[order], all_hi[order])
    name, known = grid.name, grid.names_known()
    rows = zip(mk.tolist(), ms.tolist(), me.tolist(), strict=True)
    windows = [Window(vehicle, known.get(k) or name(k), a, b, plan_id) for k, a, b in rows]
    starts = tuple(float(t[max(a - 1, 0)]) for _, a, _ in bounds)
    ends = tuple(float(arrival_at.get(b - 1, t[b - 1])) if b - 1 != n - 1 else float(arrive_at) for _, _, b in bounds)
    return TimedPlan(t, tuple(waits), float(t[0]), float(arrive_at), tuple(windows), starts, ends)


def standing_windows(plant_geometry: CellGrid, footprint, pose: Sequence[float], since: float, vehicle: str,
                     settings: TrafficSettings, plan_id: str = "") -> tuple[Window, ...]:
    """The open-ended windows of a vehicle standing at ``pose`` (x, y, theta) from ``since``: what a
    vehicle without a plan holds where it stands (the cells of the pose, footprint inflated by the margin)."""
    polygon = footprint_polygon(footprint)
    row = np.array([[float(pose[0]), float(pose[1]), float(pose[2]), 1.0]])
    samples = sample_poses(row, convex_hull(polygon), settings.margin_m)
    _, _, _, keys = plant_geometry.touched(row, polygon, samples)
    return tuple(Window(vehicle, plant_geometry.name(k), since, math.inf, plan_id) for k in np.unique(keys).tolist())


def alternatives(
    plant_geometry: CellGrid,
    footprint,
    candidates: Sequence[tuple[np.ndarray, Sequence[Part]]],
    depart_at: float,
    vehicle: str,
    lookup: WindowLookup,
    settings: TrafficSettings,
    plan_id: str = "",
) -> tuple[int, TimedPlan]:
    """Each candidate path ``(poses, parts)`` scheduled (``schedule``): the index and timed plan of
    the earliest arrival (the first on a tie). Candidates are the roadmap's zone-route alternatives
    (``corridor.core.planners.zone_route_paths``). Raises the first candidate's ``Blocked`` when
    none can be scheduled."""
    best: tuple[int, TimedPlan] | None = None
    first_block: Blocked | None = None
    for i, (poses, parts) in enumerate(candidates):
        try:
            timed = schedule(plant_geometry, footprint, poses, parts, depart_at, vehicle, lookup, settings, plan_id)
        except Blocked as blocked:
            first_block = first_block or blocked
            continue
        if best is None or timed.arrive_at < best[1].arrive_at:
            best = (i, timed)
    if best is None:
        if first_block is None:
            raise InputError("candidates", "[]", "no path to schedule")
        raise first_block
    return best


def warm() -> TimedPlan:
    """Compile (or load from the numba cache) the traffic kernels: one tiny schedule on an empty grid,
    for a service's warm-up, so the first reserved request does not pay it. Returns that plan."""
    poses = np.array([[0.0, 0.0, 0.0, 1.0], [0.5, 0.0, 0.0, 1.0], [1.0, 0.0, 0.0, 1.0]])
    box = np.array([[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]])
    return schedule(CellGrid(0.5, 0.0, 0.0), box, poses, [("hybrid_astar", 0, 3, 1.0)], 0.0, "warm-up",
                    lambda r, a: {}, TrafficSettings())
