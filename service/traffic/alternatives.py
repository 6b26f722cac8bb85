"""The zone-route alternatives a reserved plan is compared with (docs/traffic.md, *Service*):
planned in the background after the first reserved request for a (start, goal) pair, kept per
(plant version, fleet-state seq, profile, algorithm, start, goal, rank), never on a request's own
time when its plain plan would merely wait: such a request scheduled before its pair's
alternatives are ready uses the plain plan alone. A plain plan that is ``Blocked`` on its way
(not at its start or goal, which every route shares) has them planned at once instead."""

from __future__ import annotations

import contextlib
import logging
import os
import queue
import threading
from collections import OrderedDict
from collections.abc import Callable
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from corridor.core.request import RouteRequest

    from ..cache import CachedPlan
    from ..fleet_state import FleetStateHolder
    from ..plant_backend import PlantBackend

log = logging.getLogger("corridor.service")

#: Zone routes compared: the plain plan's (rank 0) and ranks 1 .. COUNT - 1.
COUNT = 3
#: Pairs kept (least recently used dropped beyond).
MAX_PAIRS = 4096
#: Nice increment of the background thread (its CPU time yields to the workers').
BACKGROUND_NICE = 10

PairKey = tuple[str, int, str, str, str, str]


def pair_key(backend: PlantBackend, seq: int, route: RouteRequest) -> PairKey:
    """The key of ``route``'s alternatives: plant version, fleet-state seq, profile, algorithm,
    start and goal (targets as text: a station id or ``x,y,theta``)."""
    from ..replies import target_text

    return (backend.version, seq, route.vehicle or "", route.algorithm.value,
            target_text(route.start), target_text(route.goal))


def plan_alternatives(backend: PlantBackend, fleet: FleetStateHolder, route: RouteRequest,
                      count: int = COUNT) -> list[CachedPlan]:
    """The plans of ``route`` along the next ``count - 1`` shortest zone routes (under the fleet
    state, as any plan; ``plan_route(..., route_rank=k)``); none for ``hybrid_astar`` or a plant
    without zones. Never in the plan cache: only the plain plan is."""
    from corridor.core.errors import CorridorError
    from corridor.core.planners import plan_route
    from corridor.core.request import Algorithm

    from ..cache import CachedPlan
    from ..replies import reply_from_route

    plant = backend.plant
    if route.algorithm is Algorithm.HYBRID_ASTAR or not plant.has_zones:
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


class AlternativesBook:
    """Alternatives per pair, planned on one background thread (started on first use)."""

    def __init__(self, plan: Callable[[PlantBackend, FleetStateHolder, RouteRequest], list[CachedPlan]]
                 = plan_alternatives) -> None:
        self._plan = plan
        self._ready: OrderedDict[PairKey, list[CachedPlan]] = OrderedDict()
        self._pending: set[PairKey] = set()
        self._lock = threading.Lock()
        self._jobs: queue.SimpleQueue = queue.SimpleQueue()
        self._thread: threading.Thread | None = None

    def ready(self, backend: PlantBackend, fleet: FleetStateHolder, route: RouteRequest | None,
              now: bool = False) -> list[CachedPlan]:
        """The pair's alternatives when they are planned already; else none, and they are queued
        for the background thread, or with ``now`` planned here (and kept) instead."""
        if route is None:
            return []
        key = pair_key(backend, fleet.seq, route)
        with self._lock:
            found = self._ready.get(key)
            if found is not None:
                self._ready.move_to_end(key)
                return found
            queued = key in self._pending
            if not queued and not now:
                self._pending.add(key)
                if self._thread is None:
                    self._thread = threading.Thread(target=self._work, name="corridor-alternatives", daemon=True)
                    self._thread.start()
        if now:
            found = self._plan(backend, fleet, route)
            self._keep(key, found)
            return found
        if not queued:
            self._jobs.put((key, backend, fleet, route))
        return []

    def asked(self) -> int:
        """How many pairs' alternatives were asked for (planned, or queued)."""
        with self._lock:
            return len(self._ready.keys() | self._pending)

    def _keep(self, key: PairKey, found: list[CachedPlan]) -> None:
        with self._lock:
            self._pending.discard(key)
            self._ready[key] = found
            while len(self._ready) > MAX_PAIRS:
                self._ready.popitem(last=False)

    def wait_idle(self, timeout: float = 30.0) -> bool:
        """True once no pair is pending (for tests and benchmarks)."""
        import time

        end = time.monotonic() + timeout
        while time.monotonic() < end:
            with self._lock:
                if not self._pending:
                    return True
            time.sleep(0.01)
        return False

    def _work(self) -> None:
        with contextlib.suppress(AttributeError, OSError):  # Linux: a thread's own nice value
            tid = threading.get_native_id()
            os.setpriority(os.PRIO_PROCESS, tid, min(os.getpriority(os.PRIO_PROCESS, tid) + BACKGROUND_NICE, 19))
        while True:
            key, backend, fleet, route = self._jobs.get()
            try:
                found = self._plan(backend, fleet, route)
            except Exception:  # noqa: BLE001 - a failed pair stays without alternatives
                log.exception("traffic: planning the zone-route alternatives failed")
                found = []
            self._keep(key, found)
