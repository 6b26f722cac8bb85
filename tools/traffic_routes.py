"""Sites and cached timed routes of ``corridor bench traffic``.

Sites are the plant's stations, then (when there are more vehicles than a run can move between
stations) parking poses drawn with a fixed seed in machine areas, collision-free and clear of
every other site's footprint. A route between two sites is planned once per ordered pair with
the in-process roadmap planner and kept with its parts' time profiles and free-running times.
"""

from __future__ import annotations

import math
import random
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from .spacetime_check import placed, polygons_overlap

#: Gap (m) every parking pose keeps from every other site's footprint.
PARKING_CLEARANCE = 0.6


@dataclass(frozen=True)
class Site:
    """A mission end: a station id or a free parking pose; ``pose`` (x, y, theta) either way."""

    label: str
    target: Any
    pose: tuple[float, float, float]


@dataclass(frozen=True)
class Route:
    """One planned site-to-site path: poses (N, 4), parts ``(kind, start, end, PartTiming)``,
    free-running pose times from 0 (``tau``), its duration and the corridor runs (``corridor_runs``:
    the stretches where the footprint touches a corridor zone, as the mutex baseline holds them)."""

    poses: np.ndarray
    parts: tuple[tuple[str, int, int, Any], ...]
    tau: np.ndarray
    duration: float
    corridor_runs: tuple[tuple[int, int, tuple[str, ...]], ...]


def sites_for(plant: Any, vehicles: int, seed: int) -> list[Site]:
    """The plant's stations, plus parking poses so that there are at least ``vehicles + max(3,
    vehicles // 5)`` sites (a vehicle always finds a free one); raises ValueError naming the plant
    when its machine areas cannot hold that many."""
    sites = [Site(f"station {s}", s, tuple(float(v) for v in plant.station(s).pose[:3])) for s in plant.stations]
    wanted = vehicles + max(3, vehicles // 5)
    if len(sites) >= wanted:
        return sites
    profile = plant.profile()
    polygon = profile.vehicle.footprint
    grown = polygon * (1.0 + 2.0 * PARKING_CLEARANCE / float(np.ptp(polygon[:, 1])))
    areas = [z for z in plant.zones.values() if z.kind == "machine_area"]
    rng = random.Random(seed)
    placed_poses = np.array([s.pose for s in sites])
    for _ in range(200_000):
        if len(sites) >= wanted:
            break
        zone = rng.choice(areas)
        x0, y0 = zone.outer.min(axis=0)
        x1, y1 = zone.outer.max(axis=0)
        pose = (rng.uniform(x0, x1), rng.uniform(y0, y1), rng.choice([0.0, 0.5, 1.0, -0.5]) * math.pi)
        if plant.area_of(pose[0], pose[1]) != zone.id or not profile.checker.pose_free(*pose):
            continue
        near = placed_poses[np.hypot(placed_poses[:, 0] - pose[0], placed_poses[:, 1] - pose[1]) < 6.0]
        if len(near):
            mine = placed(grown, np.repeat(np.array([pose]), len(near), axis=0))
            if polygons_overlap(mine, placed(grown, near)).any():
                continue
        rounded = (round(pose[0], 3), round(pose[1], 3), round(pose[2], 6))
        sites.append(Site(f"parking {len(sites)}", rounded, rounded))
        placed_poses = np.vstack([placed_poses, rounded])
    if len(sites) < wanted:
        raise ValueError(f"vehicles: plant {plant.name} holds only {len(sites)} sites (stations and parking poses), "
                         f"{wanted} are needed for {vehicles} vehicles")
    return sites


class RouteBook:
    """Routes between sites, planned on first use (``None`` when the planner finds none) and kept."""

    def __init__(self, plant: Any, sites: list[Site]):
        self.plant = plant
        self.sites = sites
        self.profile = plant.profile()
        self._routes: dict[tuple[int, int], Route | None] = {}
        self.plan_ms: list[float] = []

    def route(self, a: int, b: int) -> Route | None:
        """The route from site ``a`` to site ``b``."""
        key = (a, b)
        if key not in self._routes:
            self._routes[key] = self._plan(a, b)
        return self._routes[key]

    def _plan(self, a: int, b: int) -> Route | None:
        from corridor.core.planners import plan_route, route_request
        from corridor.core.timing import part_timing
        from corridor.core.traffic.timeline import time_path

        t0 = time.perf_counter()
        result = plan_route(self.plant, route_request(self.sites[a].target, self.sites[b].target))
        self.plan_ms.append((time.perf_counter() - t0) * 1000.0)
        if not result.ok or result.path is None:
            return None
        poses = result.path.poses
        parts = []
        for part in result.path.parts:
            first = max(part.start - 1, 0)
            parts.append((part.kind, part.start, part.end, part_timing(poses[first : part.end], part.kind,
                                                                       self.profile.speeds)))
        tau = time_path(poses, [p[:3] for p in parts], [p[3] for p in parts], 0.0)
        return Route(poses, tuple(parts), tau, float(tau[-1]), corridor_runs(self.plant, self.profile, poses))


def corridor_runs(plant: Any, profile: Any, poses: np.ndarray) -> tuple[tuple[int, int, tuple[str, ...]], ...]:
    """Per maximal run of poses whose footprint (the profile's, unpadded) touches a corridor zone's
    rectangle: (the last pose before the run, the first pose after it, the corridor zone ids the run
    touches). The mutex baseline acquires those zones at the first pose and releases them at the
    second, so a holder is the only vehicle whose footprint is in the corridor, whichever the
    direction, entering and leaving included. A run at the path's start (a site beside a corridor)
    begins at pose 0, one at its end ends at the last pose."""
    zones = [(z.id, z.outer) for z in plant.zones.values() if z.kind == "corridor"]
    if not zones or len(poses) == 0:
        return ()
    corners = placed(np.asarray(profile.vehicle.footprint, dtype=np.float64), np.asarray(poses)[:, :3])
    touching = np.zeros((len(poses), len(zones)), dtype=bool)
    for j, (_, outer) in enumerate(zones):
        rect = np.asarray(outer, dtype=np.float64)
        if _signed_area(rect) < 0:
            rect = rect[::-1]
        lo, hi = rect.min(axis=0), rect.max(axis=0)
        near = np.flatnonzero((corners[:, :, 0].max(axis=1) >= lo[0]) & (corners[:, :, 0].min(axis=1) <= hi[0])
                              & (corners[:, :, 1].max(axis=1) >= lo[1]) & (corners[:, :, 1].min(axis=1) <= hi[1]))
        if len(near):
            touching[near, j] = polygons_overlap(corners[near], np.repeat(rect[None], len(near), axis=0))
    inside = touching.any(axis=1)
    runs = []
    last = len(poses) - 1
    edges = np.flatnonzero(np.diff(np.r_[0, inside.astype(np.int8), 0]))
    for first, end in zip(edges[::2].tolist(), edges[1::2].tolist(), strict=True):
        ids = tuple(zones[j][0] for j in np.flatnonzero(touching[first:end].any(axis=0)).tolist())
        runs.append((max(first - 1, 0), min(end, last), ids))
    return tuple(runs)


def _signed_area(polygon: np.ndarray) -> float:
    x, y = polygon[:, 0], polygon[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))
