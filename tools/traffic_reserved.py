"""The ``reserved`` mode of ``corridor bench traffic``: helper A's scheduler
(``corridor.core.traffic.schedule``) against the tools' in-memory window index
(``traffic_windows.WindowTable``), in process."""

from __future__ import annotations

import itertools
import math
import time
from dataclasses import replace
from typing import Any

import numpy as np

from .traffic_routes import Route
from .traffic_sim import CANDIDATES, RETRY_S, Car, Simulation
from .traffic_windows import WindowTable

__all__ = ["ReservedSimulation", "WindowTable", "shifted", "timeline_of"]

#: Windows ending this long (s) before now are dropped.
EXPIRE_AFTER_S = 5.0


def shifted(w: Any, at: float, seconds: float) -> Any:
    """A window as the vehicle pausing ``seconds`` at ``at`` holds it."""
    if w.end <= at:
        return w
    if w.start < at:
        return replace(w, end=w.end + seconds)
    return replace(w, start=w.start + seconds, end=w.end + seconds)


class ReservedSimulation(Simulation):
    """Every mission scheduled by ``corridor.core.traffic.schedule`` and granted before it departs."""

    mode = "reserved"
    #: The fleet manager sends a vehicle standing in another's way on (``candidates``); False: the
    #: blocked vehicle only waits for it (the bench's behaviour before, for a before/after).
    send_on = True

    def setup(self) -> None:
        from corridor.core.traffic.cells import CellGrid
        from corridor.core.traffic.schedule import TrafficSettings, standing_windows

        self.settings = TrafficSettings()
        self.grid = CellGrid.of_plant(self.book.plant, self.settings.cell)
        self.table = WindowTable()
        self.plan_ids = itertools.count(1)
        self.last_expire = 0.0
        self.blocker: dict[str, tuple[str, str]] = {}  # car -> (holder, resource) of its last Blocked
        self.waiters: dict[str, set[str]] = {}  # holder -> cars retrying when it departs
        self.poked_at: dict[str, float] = {}
        self.blocked_on: dict[str, Route] = {}  # car -> the route of its last Blocked try
        self.sent_on: set[str] = set()  # standing vehicles the fleet manager sends on (any free site)
        self._site_cells: dict[int, frozenset[str]] = {}
        self._prepared: dict[int, Any] = {}
        self._warm_up()
        for car in self.cars:  # each vehicle stands at its start, open-ended, until its first plan
            pose = self.book.sites[car.site].pose
            self.table.grant(car.name, list(standing_windows(self.grid, self.book.profile, pose, 0.0, car.name,
                                                             self.settings, "start")), 0.0)

    def _warm_up(self) -> None:
        """One unmeasured schedule (numba kernels load or compile on first use)."""
        from corridor.core.traffic.schedule import schedule

        for a, b in ((0, 1), (1, 0), (0, 2)):
            route = self.book.route(a, b)
            if route is not None:
                schedule(self.grid, self.book.profile, route.poses, route.parts, 0.0, "warm-up", lambda r, t: {},
                         self.settings, "warm-up")
                return

    def depart(self, car: Car, dest: int, route: Route, now: float) -> bool:
        from corridor.core.traffic.schedule import schedule
        from corridor.core.traffic.windows import Blocked

        if now - self.last_expire > 60.0:
            self.table.expire(now - EXPIRE_AFTER_S)
            self.last_expire = now
        t0 = time.perf_counter()
        try:
            plan = schedule(self.grid, self.book.profile, route.poses, route.parts, now, car.name,
                            self.table.lookup_for(car.name), self.settings, f"p{next(self.plan_ids)}",
                            self.prepared(route))
        except Blocked as blocked:
            self.out.latency_ms.append((time.perf_counter() - t0) * 1000.0)
            self.out.blocked += 1
            self.blocker[car.name] = (blocked.vehicle, blocked.resource)
            self.blocked_on[car.name] = route
            return False
        self.table.grant(car.name, plan.windows, now)
        self.out.latency_ms.append((time.perf_counter() - t0) * 1000.0)
        self.blocker.pop(car.name, None)
        self.blocked_on.pop(car.name, None)
        self.sent_on.discard(car.name)
        by_name = {c.name: c for c in self.cars}
        for name in sorted(self.waiters.pop(car.name, ())):  # what its stand blocked may fit now
            self.retry(by_name[name], now)
        t, poses = timeline_of(plan, route.poses)
        self.begin(car, dest, route, t, poses)
        car.wake_at = float(plan.arrive_at)
        self.push(car.wake_at, car, "wake")
        return True

    def prepared(self, route: Route) -> Any:
        """The route's departure-independent scheduling work (``schedule.prepare``), done once per route:
        the plan ``schedule`` returns with it is the one it computes without."""
        from corridor.core.traffic.schedule import prepare

        key = id(route)  # routes live as long as the book, which outlives the run
        if key not in self._prepared:
            self._prepared[key] = prepare(self.grid, self.book.profile, route.poses, route.parts, self.settings)
        return self._prepared[key]

    def retry_time(self, car: Car, now: float) -> float:
        """At the end of the window that blocked the last try; when that is a vehicle standing in
        the way, when it departs (it is sent on first: it tries its own mission now), at the latest
        ``RETRY_S`` later."""
        holder, resource = self.blocker.get(car.name, ("", ""))
        ends = [w.end for w in self.table.by_resource.get(resource, ()) if w.vehicle == holder]
        end = max(ends, default=math.nan)
        if math.isfinite(end) and end > now:
            return min(end + self.settings.margin_s, now + RETRY_S)
        if holder:
            self.waiters.setdefault(holder, set()).add(car.name)
            other = next((c for c in self.cars if c.name == holder), None)
            if other is not None and other.dest is None and other.ready_at <= now \
                    and self.poked_at.get(holder) != now:
                self.poked_at[holder] = now
                self.sent_on.add(holder)
                self.retry(other, now)
        return now + RETRY_S

    def candidates(self, car: Car) -> list[int]:
        """A vehicle standing in another's way with no plan to leave is sent on by the fleet manager:
        it tries every free site, first those whose stand is off the routes it blocked (out of the
        way), each in its draw's order; any other vehicle tries the first ``CANDIDATES``."""
        free = self.free_sites(car)
        if not self.send_on or car.name not in self.sent_on:
            return free[:CANDIDATES]
        blocked = set()
        for name in self.waiters.get(car.name, ()):
            route = self.blocked_on.get(name)
            if route is not None:
                blocked.update(self.prepared(route).names)
        return sorted(free, key=lambda s: bool(self.site_cells(s) & blocked))

    def site_cells(self, site: int) -> frozenset[str]:
        """The cells a vehicle standing at ``site`` holds."""
        from corridor.core.traffic.schedule import standing_windows

        if site not in self._site_cells:
            pose = self.book.sites[site].pose
            self._site_cells[site] = frozenset(w.resource for w in standing_windows(
                self.grid, self.book.profile, pose, 0.0, "", self.settings))
        return self._site_cells[site]

    def pause(self, car: Car, at: float, seconds: float) -> None:
        """Re-time: the late vehicle and every vehicle its moved windows meet pause ``seconds``."""
        moved: set[str] = set()
        todo = [car.name]
        by_name = {c.name: c for c in self.cars}
        while todo:
            name = todo.pop()
            if name in moved:
                continue
            moved.add(name)
            self.table.replace_windows(name, [shifted(w, at, seconds) for w in self.table.by_vehicle.get(name, ())])
            todo += sorted(self.table.clashes(name, moved))
        for name in moved:
            other = by_name[name]
            if other.t is not None:
                self.shift(other, at, seconds)
            if other.delay is not None and other is not car and other.delay[0] > at:
                other.delay = (other.delay[0] + seconds, other.delay[1])
                self.push(other.delay[0], other, "delay")
        car.delay = None
        self.out.retimed += len(moved) - 1


def timeline_of(plan: Any, poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A timed plan's timeline with its waits as stands: a wait pose's time is its departure, so
    the pose is repeated at the wait's start."""
    t = np.asarray(plan.t, dtype=np.float64)
    at = {w.index: w.start for w in plan.waits}
    if not at:
        return t, poses
    order = []
    times = []
    for i in range(len(t)):
        if i in at:
            order.append(i)
            times.append(at[i])
        order.append(i)
        times.append(t[i])
    return np.array(times), poses[np.array(order)]
