"""The one adapter from the wire to the core: a decoded ``PlanRequest`` becomes a core
``RouteRequest`` here, after every check the service makes (wire version, finite numbers, limits,
vehicle and station ids). The core trusts what this module builds.

Also the service's views of a core target: its plan-cache key part and its telemetry text.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from corridor.core.request import Algorithm, Obstacles, RouteRequest, Target, canonical_pose, station_id
from corridor.schemas.wire import WIRE_VERSION, CircleObstacle, Obstacle, PlanRequest, Pose
from corridor.schemas.wire import Target as WireTarget

from .codec import ServiceError

if TYPE_CHECKING:
    from .plant_backend import PlantBackend
    from .settings import ServiceSettings

#: Limits of a request's pose ``spacing`` (m): finer would multiply the reply, coarser says nothing.
MIN_SPACING, MAX_SPACING = 0.01, 10.0


def route_request(
    request: PlanRequest, backend: PlantBackend, settings: ServiceSettings, arrived: float
) -> RouteRequest:
    """The RouteRequest of a wire request on ``backend``'s plant; ``arrived`` (perf_counter) plus
    the request's timeout (or ``default_timeout``) is its deadline. Raises ServiceError naming the
    field: bad_request, unknown_vehicle, unknown_station (checked in that order)."""
    check_request(
        request,
        max_obstacles=settings.max_obstacles,
        max_polygon_points=settings.max_polygon_points,
        max_timeout=settings.max_timeout,
    )
    vehicle = backend.vehicle_name(request.vehicle)
    start, goal = core_target(request.start), core_target(request.goal)
    backend.check_station("start", start)
    backend.check_station("goal", goal)
    timeout = request.timeout if request.timeout is not None else settings.default_timeout
    return RouteRequest(
        start=start,
        goal=goal,
        algorithm=Algorithm(request.algorithm),
        vehicle=vehicle,
        obstacles=core_obstacles(request.obstacles),
        deadline=arrived + timeout,
    )


def _finite(field: str, value: float) -> None:
    if not math.isfinite(value):
        raise ServiceError("bad_request", field, f"{field}={value!r} must be a finite number")


def check_request(
    request: PlanRequest,
    *,
    max_obstacles: int,
    max_polygon_points: int,
    max_timeout: float,
) -> None:
    """Check limits and numbers before any planning; raises ServiceError(bad_request) naming the
    field and the limit."""
    if request.v != WIRE_VERSION:
        raise ServiceError(
            "bad_request", "v", f"unsupported wire version {request.v}; this service speaks {WIRE_VERSION}"
        )
    vda = request.vda5050
    if vda is not None:
        for name in ("order_update_id", "header_id"):
            value = getattr(vda, name)
            if value < 0:
                raise ServiceError("bad_request", f"vda5050.{name}", f"vda5050.{name}={value} must be >= 0")
    if request.spacing is not None:
        _finite("spacing", request.spacing)
        if not MIN_SPACING <= request.spacing <= MAX_SPACING:
            raise ServiceError(
                "bad_request",
                "spacing",
                f"spacing={request.spacing} must be between {MIN_SPACING} and {MAX_SPACING} metres",
            )
    for name in ("start", "goal"):
        target = getattr(request, name)
        if isinstance(target, tuple):  # a pose array not yet turned into a Pose
            target = Pose(*target)
        if isinstance(target, Pose):
            for axis in ("x", "y", "theta"):
                _finite(f"{name}.{axis}", getattr(target, axis))
        elif not isinstance(target, int) and not core_target(target):
            raise ServiceError("bad_request", name, f"{name}: empty station id")
    if request.timeout is not None:
        _finite("timeout", request.timeout)
        if request.timeout <= 0:
            raise ServiceError("bad_request", "timeout", f"timeout={request.timeout} must be > 0 seconds")
        if request.timeout > max_timeout:
            raise ServiceError(
                "bad_request",
                "timeout",
                f"timeout={request.timeout} s is over the limit max_timeout={max_timeout} s",
            )
    if len(request.obstacles) > max_obstacles:
        raise ServiceError(
            "bad_request",
            "obstacles",
            f"{len(request.obstacles)} obstacles is over the limit max_obstacles={max_obstacles}",
        )
    for i, obstacle in enumerate(request.obstacles):
        where = f"obstacles[{i}]"
        if isinstance(obstacle, CircleObstacle):
            for axis in ("x", "y", "radius"):
                _finite(f"{where}.{axis}", getattr(obstacle, axis))
            if obstacle.radius <= 0:
                raise ServiceError(
                    "bad_request", f"{where}.radius", f"{where}.radius={obstacle.radius} must be > 0"
                )
        else:
            if len(obstacle.points) < 3:
                raise ServiceError("bad_request", f"{where}.points", f"{where}: a polygon needs >= 3 points")
            if len(obstacle.points) > max_polygon_points:
                raise ServiceError(
                    "bad_request",
                    f"{where}.points",
                    f"{where}: {len(obstacle.points)} points is over the limit "
                    f"max_polygon_points={max_polygon_points}",
                )
            for j, (px, py) in enumerate(obstacle.points):
                _finite(f"{where}.points[{j}]", px)
                _finite(f"{where}.points[{j}]", py)


def core_target(target: WireTarget) -> Target:
    """The core form of a wire target: a canonical station id (``13``, ``"13"`` and
    ``{"kind": "station", "id": "13"}`` -> ``"13"``) or an ``(x, y, theta)`` pose, heading
    wrapped into [-pi, pi]. No checks (a pose must be finite)."""
    if isinstance(target, Pose):
        return canonical_pose(target.x, target.y, target.theta)
    if isinstance(target, tuple):
        return canonical_pose(*target)
    return station_id(target if isinstance(target, int | str) else target.id)


def core_obstacles(obstacles: list[Obstacle]) -> Obstacles:
    """The core form of checked wire obstacles."""
    circles = tuple(
        (float(o.x), float(o.y), float(o.radius)) for o in obstacles if isinstance(o, CircleObstacle)
    )
    polygons = tuple(
        tuple((float(x), float(y)) for x, y in o.points) for o in obstacles if not isinstance(o, CircleObstacle)
    )
    return Obstacles(circles, polygons)


def target_key(target: Target) -> tuple:
    """A hashable plan-cache key part for a core target (poses rounded to 1 micrometre / microradian)."""
    if isinstance(target, str):
        return ("station", target)
    x, y, theta = target
    return ("pose", round(x, 6), round(y, 6), round(theta, 6))


def target_text(target: Target) -> str:
    """A short human form of a target for telemetry records."""
    if isinstance(target, str):
        return target
    x, y, theta = target
    return f"{x:.3f},{y:.3f},{theta:.4f}"
