"""The service's view of one loaded ``corridor.core.plant.Plant``: planning through
``corridor.core`` (the core's RouteResult; ``replies`` makes wire replies of it), vehicle and
station checks, preparing the plant's fields and legs, reloading its file.
"""

from __future__ import annotations

import contextlib
import gc
import logging
import re
import threading
import time
from pathlib import Path

from corridor.core.errors import CorridorError
from corridor.core.leg_preparation import LegPreparation, prepare_legs
from corridor.core.planners import LegCache, RouteResult, plan_route
from corridor.core.plant import CacheLimits, Plant, VehicleProfile, load_plant
from corridor.core.request import Pose, RouteRequest, StationId, Target

from .codec import ServiceError

log = logging.getLogger("corridor.service")

_DECIMAL = re.compile(r"-?[0-9]+")


class PlantBackend:
    """One prepared plant: ``plan`` (on a worker thread), vehicle names, station checks."""

    def __init__(self, plant: Plant, source: str | None = None) -> None:
        self.plant = plant
        self.source = source
        self.id = plant.name
        self.version = plant.version
        self.prepared = False
        self.snapshot_read = False  # the prepared-leg snapshot beside the plant file (load_leg_snapshot)
        self.leg_reports: list[LegPreparation] = []

    # -- vehicles ----------------------------------------------------------------------------
    def default_vehicle(self) -> str:
        """The profile used when a request names none."""
        return self.plant.default_vehicle

    def vehicle_name(self, requested: str | None) -> str:
        """The resolved profile name; ServiceError(unknown_vehicle) names the known ones."""
        if requested is None:
            return self.default_vehicle()
        if requested not in self.plant.profiles:
            raise ServiceError(
                "unknown_vehicle",
                "vehicle",
                f"vehicle={requested!r}: plant {self.id} has profiles {', '.join(self.plant.profiles)}",
            )
        return requested

    def check_station(self, role: str, target: Target) -> None:
        """ServiceError(unknown_station) naming ``role`` (start or goal) for a station id the
        plant does not define (decided on the Zenoh thread, before any planning)."""
        if isinstance(target, str) and target not in self.plant.stations:
            shown = target if _DECIMAL.fullmatch(target) else repr(target)
            known = ", ".join(self.station_ids())
            raise ServiceError("unknown_station", role, f"{role}={shown}: unknown station; known: {known}")

    def station_ids(self) -> list[StationId]:
        """Every station id, in plant order."""
        return [station.id for station in self.plant.stations.values()]

    # -- planning ----------------------------------------------------------------------------
    def plan(self, request: RouteRequest, leg_cache: LegCache | None) -> RouteResult:
        """Plan ``request`` with the core (blocking; call from a worker thread): the core's
        RouteResult; CorridorError for input the core refuses."""
        return plan_route(self.plant, request, leg_cache=leg_cache)

    def prepare(self, threads: int = 1, stop: threading.Event | None = None) -> float:
        """Compute the 2D heuristic field of every fixed leg goal for every vehicle profile (what
        ``Plant.prepare`` does; ``load_backend`` built the zone routing's lookups), then reads the
        prepared-leg snapshot (``load_leg_snapshot``: a cold start read it before ready) and
        prepares the legs it lacks between fixed roadmap poses (``corridor.core.leg_preparation``), on
        ``threads`` threads (the kernels release the GIL), and move what now exists out of the
        garbage collector's sight (``freeze_long_lived``).
        Returns the seconds taken. Fields and legs a request needs before this finishes are
        computed on demand."""
        from concurrent.futures import ThreadPoolExecutor

        began = time.perf_counter()
        plant = self.plant
        goals = plant.fixed_goals()
        jobs = [(profile, goal) for profile in plant.profiles.values() for goal in goals]

        def field(job: tuple[VehicleProfile, Pose]) -> None:
            profile, goal = job
            if stop is not None and stop.is_set():
                return
            with contextlib.suppress(CorridorError):
                profile.field(goal, complete=True)

        if threads <= 1:
            for job in jobs:
                field(job)
        else:
            with ThreadPoolExecutor(max_workers=threads, thread_name_prefix="prepare") as pool:
                list(pool.map(field, jobs))
        fields_s = time.perf_counter() - began
        load_leg_snapshot(self)  # legs read from the snapshot are not searched again
        self.leg_reports = prepare_legs(plant, threads=threads, stop=stop, on_plan=self._warm_reply)
        self.prepared = stop is None or not stop.is_set()
        if self.prepared:
            legs = sum(r.legs for r in self.leg_reports)
            mib = sum(r.nbytes for r in self.leg_reports) / 2**20
            log.info(
                "plant %s: heuristic fields in %.2f s; %d prepared legs (%.1f MiB) in %.2f s",
                self.id, fields_s, legs, mib, sum(r.seconds for r in self.leg_reports),
            )
            freeze_long_lived()
        return time.perf_counter() - began

    def _warm_reply(self, result: RouteResult) -> None:
        """Build the reply of a preparation plan: its fixed parts and prepared legs enter the
        plant's reply memo (``replies.reply_parts``), so uncached requests find them there."""
        from .replies import reply_from_route

        try:
            reply_from_route(result, self.plant)
        except Exception:  # noqa: BLE001 - a warming failure must not stop the preparation
            log.debug("building a preparation plan's reply failed", exc_info=True)

    def reloaded(self) -> PlantBackend:
        """Load this plant's file again (the same backend if it has no file)."""
        if not self.source:
            return self
        return load_backend(self.source, self.plant.cache_limits)


def freeze_long_lived() -> None:
    """Collect garbage once, then exempt every object alive now (the loaded plants, their graphs,
    fields and prepared legs, the compiled kernels' objects) from the cyclic garbage collector
    (``gc.freeze``). A full collection otherwise walks these ~140 000 objects: 100 ms idle and
    several times that on a loaded machine, landing inside whichever request triggered it."""
    gc.unfreeze()
    gc.collect()
    gc.freeze()


def load_backend(path: str | Path | None, cache_limits: CacheLimits | None = None) -> PlantBackend:
    """Load one plant (``None`` = the embedded default plant) with ``cache_limits`` per vehicle
    profile (default ``CacheLimits()``); ``prepare`` it separately."""
    from corridor.core.plant import default_plant_path

    source = Path(path) if path else Path(default_plant_path())
    log.info("loading plant %s (map, zones, segments; a first start compiles the map kernels)", source.name)
    began = time.perf_counter()
    plant = load_plant(source, cache_limits=cache_limits)
    routing_s = plant.prepare_routing()  # before ready: the first request builds no zone lookup or routing graph
    backend = PlantBackend(plant, str(source))
    log.info("plant %s loaded in %.2f s from %s (zone lookups %.2f s)", backend.id, time.perf_counter() - began,
             source, routing_s)
    return backend


def load_leg_snapshot(backend: PlantBackend) -> int:
    """Store the prepared legs of the snapshot beside the plant file (``corridor plant prepare``),
    each one checked (``corridor.service.leg_snapshot``), once per backend; logs what it read.
    Returns the legs stored (0 on a later call, or for a plant without zones)."""
    from corridor.service.leg_snapshot import load_snapshot, snapshot_path

    if backend.snapshot_read or not backend.plant.has_zones:
        return 0
    backend.snapshot_read = True
    began = time.perf_counter()
    read = load_snapshot(backend.plant, snapshot_path(backend.source or backend.plant.path))
    if read.skipped is not None:
        log.info("plant %s: no prepared-leg snapshot used (%s: %s)", backend.id, read.path.name, read.skipped)
        return 0
    log.info("plant %s: %d prepared legs read from %s in %.2f s%s", backend.id, read.legs, read.path.name,
             time.perf_counter() - began, f"; {read.refused} refused, e.g. {read.reasons[0]}" if read.refused else "")
    return read.legs


def load_backends(paths: list[str], cache_limits: CacheLimits | None = None) -> list[PlantBackend]:
    """Every plant of the settings (the default plant when none is given)."""
    return [load_backend(p, cache_limits) for p in (paths or [None])]
