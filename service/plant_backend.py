"""The service's view of one loaded plant: planning through ``corridor.core`` and the static
replies (stations, plant summary). The only service module that touches the core's Plant.
"""

from __future__ import annotations

import contextlib
import logging
import threading
import time
from pathlib import Path
from typing import Any

from corridor.schemas.wire import (
    ErrorInfo,
    PlanReply,
    PlanRequest,
    PlantSummary,
    StationInfo,
    StationsReply,
    VehicleInfo,
)

from .codec import ServiceError, core_target

log = logging.getLogger("corridor.service")

ALGORITHMS = ["roadmap", "waypoint", "hybrid_astar"]


def _items(collection: Any) -> list[Any]:
    if collection is None:
        return []
    if isinstance(collection, dict):
        return list(collection.values())
    return list(collection)


class PlantBackend:
    """One prepared plant: ``plan`` (on a worker thread), vehicle names, static replies."""

    def __init__(self, plant: Any, source: str | None = None) -> None:
        self.plant = plant
        self.source = source
        self.id = str(getattr(plant, "id", None) or plant.name)
        self.version = str(plant.version)
        self._vehicles = self._vehicle_names()
        self._station_ids = {str(i) for i in self.station_ids()}
        self.prepared = False

    # -- vehicles ----------------------------------------------------------------------------
    def _profiles(self) -> list[Any]:
        for name in ("profiles", "vehicles", "vehicle_profiles"):
            value = getattr(self.plant, name, None)
            if value is not None:
                return _items(value)
        return []

    def _vehicle_names(self) -> list[str]:
        names = []
        for profile in self._profiles():
            name = getattr(profile, "name", None)
            if name is None:
                name = getattr(getattr(profile, "vehicle", None), "name", None)
            if name is not None:
                names.append(str(name))
        return names

    def default_vehicle(self) -> str:
        """The profile used when a request names none."""
        name = getattr(self.plant, "default_vehicle", None) or getattr(self.plant, "default_profile", None)
        if name is not None and not isinstance(name, str):
            name = getattr(name, "name", None)
        if name:
            return str(name)
        return self._vehicles[0] if self._vehicles else ""

    def vehicle_name(self, requested: str | None) -> str:
        """The resolved profile name; ServiceError(unknown_vehicle) names the known ones."""
        if requested is None:
            return self.default_vehicle()
        if self._vehicles and requested not in self._vehicles:
            raise ServiceError(
                "unknown_vehicle",
                "vehicle",
                f"vehicle={requested!r}: plant {self.id} has profiles {', '.join(self._vehicles)}",
            )
        return requested

    def check_stations(self, request: PlanRequest) -> None:
        """ServiceError(unknown_station) naming ``start`` or ``goal`` for a station id the plant
        does not define (decided on the Zenoh thread, before any planning)."""
        for name in ("start", "goal"):
            target = core_target(getattr(request, name))
            if not isinstance(target, tuple) and str(target) not in self._station_ids:
                known = ", ".join(str(i) for i in self.station_ids())
                raise ServiceError("unknown_station", name, f"{name}={target!r}: unknown station; known: {known}")

    # -- planning ----------------------------------------------------------------------------
    def plan(self, request: PlanRequest, deadline: float, leg_cache: Any) -> PlanReply:
        """Plan ``request`` with the core (blocking; call from a worker thread)."""
        from corridor.core.errors import CorridorError
        from corridor.core.planners import plan_route
        from corridor.service.replies import reply_from_error, reply_from_route

        try:
            result = plan_route(
                self.plant,
                core_target(request.start),
                core_target(request.goal),
                request.algorithm,
                vehicle=request.vehicle,
                obstacles=request.obstacles,
                deadline=deadline,
                leg_cache=leg_cache if request.use_cache else None,
            )
        except CorridorError as exc:
            return reply_from_error(exc, request.algorithm, self.plant)
        return reply_from_route(result, self.plant)

    def error_reply(self, error: ErrorInfo, algorithm: str) -> PlanReply:
        """An error PlanReply of this plant."""
        return PlanReply(
            status="error",
            algorithm=algorithm,
            plant=self.id,
            plant_version=self.version,
            error=error,
        )

    # -- static replies ----------------------------------------------------------------------
    def station_ids(self) -> list[Any]:
        """Every station id."""
        return [station.id for station in _items(getattr(self.plant, "stations", None))]

    def stations_reply(self) -> StationsReply:
        """The stations with their docking poses."""
        stations = []
        for station in _items(getattr(self.plant, "stations", None)):
            x, y, theta = (float(v) for v in station.pose[:3])
            zone = getattr(station, "zone", None)
            if zone is None:
                zone = getattr(station, "area", None)
            stations.append(
                StationInfo(
                    id=station.id,
                    x=x,
                    y=y,
                    theta=theta,
                    name=str(getattr(station, "name", "") or ""),
                    zone="" if zone is None else str(getattr(zone, "id", zone)),
                    node=getattr(station, "node", None),
                )
            )
        return StationsReply(status="ok", plant=self.id, plant_version=self.version, stations=stations)

    def summary_reply(self) -> PlantSummary:
        """What is loaded: grid size and origin, vehicle profiles, counts, version."""
        grid = getattr(self.plant, "grid", None)
        rows, cols = (int(n) for n in grid.occupied.shape) if grid is not None else (0, 0)
        resolution = float(grid.resolution) if grid is not None else 0.0
        origin = (
            (float(grid.origin_x), float(grid.origin_y), float(getattr(grid, "origin_yaw", 0.0)))
            if grid is not None
            else (0.0, 0.0, 0.0)
        )
        vehicles = []
        for profile in self._profiles():
            vehicle = getattr(profile, "vehicle", profile)
            footprint = getattr(vehicle, "footprint", None)
            vehicles.append(
                VehicleInfo(
                    name=str(getattr(profile, "name", getattr(vehicle, "name", ""))),
                    footprint=[(float(p[0]), float(p[1])) for p in footprint]
                    if footprint is not None
                    else [],
                    min_turning_radius=float(getattr(vehicle, "min_turning_radius", 0.0)),
                    allow_reverse=bool(getattr(vehicle, "allow_reverse", True)),
                    padding=float(getattr(vehicle, "padding", 0.0)),
                )
            )
        return PlantSummary(
            status="ok",
            plant=self.id,
            plant_version=self.version,
            name=str(getattr(self.plant, "name", self.id)),
            source=self.source or "",
            resolution=resolution,
            rows=rows,
            cols=cols,
            origin=origin,
            width_m=cols * resolution,
            height_m=rows * resolution,
            vehicles=vehicles,
            default_vehicle=self.default_vehicle(),
            stations=len(_items(getattr(self.plant, "stations", None))),
            zones=len(_items(getattr(self.plant, "zones", None))),
            algorithms=list(ALGORITHMS),
        )

    def prepare(self, threads: int = 1, stop: threading.Event | None = None) -> float:
        """Compute the 2D heuristic field of every fixed leg goal for every vehicle profile (what
        ``Plant.prepare`` does) on ``threads`` threads (the kernels release the GIL). Returns the
        seconds taken. Fields a request needs before this finishes are computed on demand."""
        from concurrent.futures import ThreadPoolExecutor

        from corridor.core.errors import CorridorError

        began = time.perf_counter()
        plant = self.plant
        if not hasattr(plant, "fixed_goals") or not hasattr(plant, "profile"):
            plant.prepare()
            self.prepared = True
            return time.perf_counter() - began
        goals = plant.fixed_goals()
        jobs = [(plant.profile(name), goal) for name in self._vehicles or [None] for goal in goals]

        def field(job: tuple[Any, Any]) -> None:
            profile, goal = job
            if stop is not None and stop.is_set():
                return
            with contextlib.suppress(CorridorError):
                profile.field(goal)

        if threads <= 1:
            for job in jobs:
                field(job)
        else:
            with ThreadPoolExecutor(max_workers=threads, thread_name_prefix="prepare") as pool:
                list(pool.map(field, jobs))
        self.prepared = stop is None or not stop.is_set()
        return time.perf_counter() - began

    def warm_kernels(self) -> float:
        """Plan one station pair so every numba kernel is compiled or loaded from the cache before
        the first request (a cold numba cache compiles here, not inside a request's deadline).
        Returns the seconds taken."""
        began = time.perf_counter()
        ids = self.station_ids()
        if len(ids) >= 2:
            from corridor.core.planners import plan_route

            algorithm = "roadmap" if getattr(self.plant, "has_zones", True) else "hybrid_astar"
            try:
                plan_route(self.plant, ids[0], ids[1], algorithm)
            except Exception:  # noqa: BLE001 - a warm-up failure must not stop the service
                log.warning("kernel warm-up plan %s -> %s failed", ids[0], ids[1], exc_info=True)
        return time.perf_counter() - began

    def reloaded(self) -> PlantBackend:
        """Load this plant's file again (the same backend if it has no file)."""
        if not self.source:
            return self
        return load_backend(self.source)


def load_backend(path: str | Path | None) -> PlantBackend:
    """Load one plant (``None`` = the embedded default plant); ``prepare`` it separately."""
    from corridor.core.plant import default_plant_path, load_plant

    source = Path(path) if path else Path(default_plant_path())
    began = time.perf_counter()
    plant = load_plant(source)
    backend = PlantBackend(plant, str(source))
    log.info("plant %s loaded in %.2f s from %s", backend.id, time.perf_counter() - began, source)
    return backend


def load_backends(paths: list[str]) -> list[PlantBackend]:
    """Every plant of the settings (the default plant when none is given)."""
    return [load_backend(p) for p in (paths or [None])]
