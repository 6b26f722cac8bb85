"""The planning service's lifecycle: ``PlanService(settings).start()`` loads and prepares the
plants, opens the Zenoh session, warms up and declares every plant's endpoint; ``reload`` swaps
in changed plant files; ``close`` drains and undeclares. One session, one worker pool, one
fleet-wide plan cache and single-flight table shared by every plant (docs/service.md).

Threads: Zenoh calls the queryable callbacks (``queryables``, ``admission``); planning runs on
the WorkerPool, never on a Zenoh thread.
"""

from __future__ import annotations

import logging
import os
import secrets
import socket
import threading
import time
from typing import Any

from corridor.core.planners import plan_route
from corridor.core.request import Algorithm, RouteRequest
from corridor.schemas.keys import QUERYABLES

from . import precompile
from .cache import new_leg_cache, plan_key, warm_up
from .codec import ServiceError
from .first_answer import await_answer_kernels, hold_searches
from .instance import Instance
from .plant_backend import PlantBackend, load_backends, load_leg_snapshot
from .queryables import PlantEndpoint
from .replies import plan_reply, reply_from_route
from .router_watch import RouterWatch
from .settings import ServiceSettings, zenoh_config
from .startup_log import compile_log, summary

log = logging.getLogger("corridor.service")

#: Seconds a draining instance still plans queries routed to it before routers saw its hand-over.
HANDOVER_S = 0.2


def default_instance_id() -> str:
    """``<host>-<pid>-<random>`` with characters safe in a key expression."""
    host = "".join(c if c.isalnum() or c in "-_." else "-" for c in socket.gethostname()) or "host"
    return f"{host}-{os.getpid()}-{secrets.token_hex(2)}"


def warm_kernels(backend: PlantBackend) -> float:
    """Plan one station pair of ``backend``'s plant so every numba kernel is compiled or loaded
    from the cache before the first request (a cold numba cache compiles here, not inside a
    request's deadline). Returns the seconds taken."""
    began = time.perf_counter()
    ids = backend.station_ids()
    if len(ids) >= 2:
        plant = backend.plant
        algorithm = Algorithm.ROADMAP if plant.has_zones else Algorithm.HYBRID_ASTAR
        try:
            # the reply too: its path metrics kernels would otherwise load inside a request
            reply_from_route(plan_route(plant, RouteRequest(ids[0], ids[1], algorithm)), plant)
            if not precompile.compiles_in_background():  # else the helper caches them after ready
                precompile.traffic_kernels()  # the traffic scheduler's cell kernels (reserved plans)
        except Exception:  # noqa: BLE001 - a warm-up failure must not stop the service
            log.warning("kernel warm-up plan %s -> %s failed", ids[0], ids[1], exc_info=True)
    return time.perf_counter() - began


class PlanService:
    """A running planning service: ``PlanService(settings).start()`` ... ``close()``. Its
    ``instance`` holds what the plant endpoints share (``cache``, ``pool``, ... name its parts)."""

    def __init__(self, settings: ServiceSettings, backends: list[PlantBackend] | None = None) -> None:
        self.settings = settings
        self.instance = Instance(settings.instance_id or default_instance_id(), settings)
        self.instance_id = self.instance.id
        self.cache, self.flights = self.instance.cache, self.instance.flights
        self.timer, self.pool = self.instance.timer, self.instance.pool
        self._backends = backends
        self.endpoints: dict[str, PlantEndpoint] = {}
        self.session: Any = None
        self.routers = RouterWatch()  # logs losing the last Zenoh router and regaining one
        self.startup_s = 0.0
        self._closed = threading.Event()
        self._preparer: threading.Thread | None = None
        self.metrics: Any = None  # a metrics.MetricsServer with ``metrics_port`` set

    @property
    def state(self) -> str:
        """starting, serving, draining or stopped (the instance's)."""
        return self.instance.state

    @state.setter
    def state(self, value: str) -> None:
        self.instance.state = value

    @property
    def started_monotonic(self) -> float:
        return self.instance.started_monotonic

    def start(self) -> PlanService:
        """Load and prepare the plants (unless given), open the session, declare, warm up."""
        began = time.perf_counter()
        import zenoh

        config = zenoh_config(self.settings)  # a bad Zenoh configuration fails before any loading
        backends = self._backends
        if backends is None:
            with compile_log(log):  # a first start compiles the map kernels while loading
                backends = load_backends(self.settings.plants, self.settings.cache_limits())
        seen: set[str] = set()
        for backend in backends:
            if backend.id in seen:
                raise ServiceError("bad_request", "plants", f"plant id {backend.id!r} is served twice")
            seen.add(backend.id)
        self.session = zenoh.open(config)
        try:
            self.routers.declare(self.session)
            for backend in backends:
                endpoint = PlantEndpoint(self.instance, backend)
                self.endpoints[backend.id] = endpoint
            if self.settings.warm_kernels:
                # the search kernel a helper compiles on an empty numba cache (it goes on with the
                # kernels no first plan needs while this process gets ready and answers); with
                # prepared legs, searches wait for it at the gate and station pairs are answered now
                if precompile.first_answer_mode():  # station pairs from the snapshots' legs, no search kernel
                    hold_searches(log)
                    for endpoint in self.endpoints.values():
                        load_leg_snapshot(endpoint.backend)
                    await_answer_kernels()
                else:
                    precompile.join(log, first_plan=True)
                for endpoint in self.endpoints.values():
                    log.info(
                        "plant %s: numba kernels: one plan to compile them or load them from the numba cache "
                        "(an empty numba cache compiles for about 20 CPU seconds; `corridor warm` does it ahead)",
                        endpoint.backend.id,
                    )
                    with compile_log(log) as compiled:
                        seconds = warm_kernels(endpoint.backend)
                    log.info(summary(compiled, seconds, f"plant {endpoint.backend.id}: numba kernels warm"))
            if self.settings.prepare == "before_ready" or self.settings.warm_up:
                precompile.join(log)  # its background kernels: the complete backward search
                for endpoint in self.endpoints.values():
                    self._prepare(endpoint.backend, self.pool.workers)
            if self.settings.warm_up:
                for endpoint in self.endpoints.values():
                    self.warm_up(endpoint)
            for endpoint in self.endpoints.values():
                endpoint.declare(self.session)
            if self.settings.metrics_port is not None:
                from .metrics import MetricsServer  # prometheus-client only when metrics are asked for

                self.metrics = MetricsServer(
                    self.instance, self.endpoints, self.settings.metrics_host, self.settings.metrics_port
                )
                log.info(
                    "Prometheus metrics on http://%s:%d/metrics", self.settings.metrics_host, self.metrics.port
                )
        except BaseException:
            self.close()
            raise
        self.state = "serving"
        self.startup_s = time.perf_counter() - began
        pending = [e.backend for e in self.endpoints.values() if not e.backend.prepared]
        if self.settings.prepare == "background" and pending:
            self._preparer = threading.Thread(
                target=self._prepare_after_helper, args=(pending,), name="prepare", daemon=True
            )
            self._preparer.start()
        return self

    def _prepare_after_helper(self, backends: list[PlantBackend]) -> None:
        """The background preparation: after the compile helper (if one still runs) has cached the
        complete backward search, so this process loads it rather than compiling it too."""
        precompile.join(log)
        for backend in backends:
            if self._closed.is_set():
                return
            self._prepare(backend, 1)

    def _prepare(self, backend: PlantBackend, threads: int) -> None:
        log.info(
            "plant %s: computing the heuristic fields of its fixed goals on %d thread(s)", backend.id, threads
        )
        seconds = backend.prepare(threads, stop=self._closed)
        if backend.prepared:
            log.info("plant %s prepared (heuristic fields) in %.2f s on %d thread(s)", backend.id, seconds, threads)

    def warm_up(self, endpoint: PlantEndpoint) -> tuple[int, int]:
        """Plan every ordered station pair of ``endpoint``'s plant into the caches."""
        backend = endpoint.backend
        ids = backend.station_ids()
        pairs = [(a, b) for a in ids for b in ids if a != b]

        def plan_one(start: str, goal: str) -> Any:
            deadline = time.perf_counter() + self.settings.max_timeout
            route = RouteRequest(start, goal, Algorithm.ROADMAP, backend.default_vehicle(), deadline=deadline)
            reply, poses = plan_reply(backend.plant, route.algorithm, lambda: backend.plan(route, endpoint.leg_cache))
            if poses is not None:
                self.cache.put(plan_key(backend, route), reply, poses)
            return reply

        ok, failed = warm_up(
            pairs, plan_one, total=len(pairs), workers=self.pool.workers, label=f"warm-up {backend.id}",
            show_progress=self.settings.progress_bars(),
        )
        log.info("warm-up of %s: %d station pairs cached, %d failed", backend.id, ok, failed)
        return ok, failed

    def ready_line(self) -> str:
        """The one log line that says the service is up, with every key expression."""
        parts = [f"ready in {self.startup_s:.2f} s: instance {self.instance_id}"]
        for plant, endpoint in self.endpoints.items():
            keys = endpoint.keys
            parts.append(
                f"plant {plant} (version {endpoint.backend.version}): "
                + " ".join(keys[name] for name in QUERYABLES)
                + f" records {keys['records']} liveliness {keys['liveliness']}"
            )
        parts.append(f"workers {self.pool.workers}, queue {self.pool.queue_size}, prepare {self.settings.prepare}")
        return "; ".join(parts)

    def reload(self, plant_id: str | None = None) -> list[str]:
        """Reload plant files from disk; returns the ids whose version changed. A file that now
        names another plant is refused (logged as an error; the loaded plant keeps serving): the
        name is every key expression of the plant, so renaming needs a restart."""
        changed = []
        for endpoint in list(self.endpoints.values()):
            if plant_id is not None and endpoint.backend.id != plant_id:
                continue
            backend = endpoint.backend.reloaded()
            if backend.id != endpoint.backend.id:
                log.error(
                    "reload of plant %s refused: %s now names plant %r; a plant keeps its name (its key "
                    "expressions corridor/%s/...) while the service runs: restart to rename. "
                    "Keeping version %s",
                    endpoint.backend.id,
                    backend.source,
                    backend.id,
                    endpoint.backend.id,
                    endpoint.backend.version,
                )
                continue
            if backend is not endpoint.backend and backend.version != endpoint.backend.version:
                self._prepare(backend, 1)
            if self._replace_backend(endpoint, backend):
                changed.append(backend.id)
        return changed

    def _replace_backend(self, endpoint: PlantEndpoint, backend: PlantBackend) -> bool:
        """Swap a reloaded plant into ``endpoint``; a new version drops this plant's cached plans
        and legs (other plants keep theirs). Returns True when the version changed."""
        old = endpoint.backend
        endpoint.plant.backend = backend
        if backend.version == old.version:
            return False
        endpoint.clear_static()
        endpoint.plant.leg_cache = new_leg_cache(self.settings)
        dropped = self.cache.invalidate_plant(backend.id, keep_version=backend.version)
        problem = endpoint.fleet.rebase(backend)
        if problem is not None:
            log.error("plant %s: the fleet state held does not fit version %s (%s): nothing blocked", backend.id,
                      backend.version, problem)  # fmt: skip
        log.info(
            "plant %s: version %s -> %s, %d cached plans dropped",
            backend.id,
            old.version,
            backend.version,
            dropped,
        )
        return True

    @property
    def taking_plans(self) -> bool:
        """Plan queries are admitted (``Instance.taking_plans``)."""
        return self.instance.taking_plans

    def close(self) -> None:
        """Drain: hand plan queries over to other instances (``hand_over_plan``), answer waiting
        ones ``overloaded`` at once, give running plans ``drain_timeout`` seconds (then answer them
        ``overloaded`` and cut their kernels), then undeclare the token and close the session (the
        queryables with it). Every accepted request is answered before the session closes. Safe
        to call twice."""
        if self._closed.is_set():
            return
        self._closed.set()
        self.state = "draining"
        handover = 0.0
        if self.session is not None:
            # plan queries sent here before the others saw the hand-over are still planned
            handover = min(HANDOVER_S, self.settings.drain_timeout)
            for endpoint in self.endpoints.values():
                endpoint.hand_over_plan(handover)
            time.sleep(handover)
        waiting, running = self.pool.close(self.settings.drain_timeout - handover)
        if waiting or running:
            log.warning(
                "drain: %d waiting plan requests answered 'overloaded' at once, %d still running at the end",
                waiting,
                running,
            )
        self.timer.close()
        self.state = "stopped"
        precompile.abandon()  # a compile helper still at its background kernels (the preparer waits for it)
        if self._preparer is not None:
            self._preparer.join(5.0)  # stops after the field being computed
        if self.metrics is not None:
            self.metrics.close()
            self.metrics = None
        for endpoint in self.endpoints.values():
            endpoint.close()
        self.routers.close()
        if self.session is not None:
            self.session.close()
            self.session = None

    def __enter__(self) -> PlanService:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()
