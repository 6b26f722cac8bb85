"""The one adapter from the wire to the core: a decoded ``PlanRequest`` becomes a core
``RouteRequest`` here, after every check the service makes (wire version, finite numbers, limits,
vehicle and station ids); a fleet state's obstacles go through the same obstacle checks
(``check_obstacles``, ``core_obstacles``), and a peer's shared plan reply gives its planner poses
here (``reply_poses``). The core trusts what this module builds.

Decoded requests hold ``Pose`` objects for pose targets (``codec`` turns pose arrays into them).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from corridor.core.request import Algorithm, Obstacles, RouteRequest, Target, canonical_pose, station_id
from corridor.schemas.path_sampling import sample_parts
from corridor.schemas.vda5050_state import StateError
from corridor.schemas.wire import WIRE_VERSION, CircleObstacle, Obstacle, PlanReply, PlanRequest, Pose, Vda5050State
from corridor.schemas.wire import Target as WireTarget

from .codec import ServiceError
from .state_start import state_target

if TYPE_CHECKING:
    from .plant_backend import PlantBackend
    from .settings import ServiceSettings

#: Limits of a request's pose ``spacing`` (m): finer would multiply the reply, coarser says nothing.
MIN_SPACING, MAX_SPACING = 0.01, 10.0
#: VDA 5050's ``headerId`` and ``orderUpdateId`` are uint32.
MAX_UINT32 = 2**32 - 1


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
        max_request_id_chars=settings.max_request_id_chars,
    )
    vehicle = profile_name(request, backend)
    if isinstance(request.start, Vda5050State):
        try:
            start = state_target(request.start.state, backend.plant)
        except StateError as exc:
            raise ServiceError("bad_request", exc.field, str(exc)) from None
    else:
        start = core_target(request.start)
    goal = core_target(request.goal)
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


def profile_name(request: PlanRequest, backend: PlantBackend) -> str:
    """The vehicle profile a request plans for: ``profile``, else (deprecated, for one release) a
    ``vehicle`` naming a profile of the plant when ``reserve`` is false, else the plant's default.
    ServiceError(unknown_vehicle) naming ``profile`` for a profile the plant does not have."""
    if request.profile is not None:
        try:
            return backend.vehicle_name(request.profile)
        except ServiceError as exc:
            raise ServiceError("unknown_vehicle", "profile", exc.message.replace("vehicle=", "profile=", 1)) from None
    if request.vehicle is not None and not request.reserve and request.vehicle in backend.plant.profiles:
        return request.vehicle
    return backend.vehicle_name(None)


def check_traffic(request: PlanRequest) -> None:
    """The traffic fields: ``depart_at`` a finite time >= 0 (s since the epoch), ``reserve`` only
    with a ``vehicle`` id, ids non-empty; raises ServiceError(bad_request) naming the field."""
    if request.depart_at is not None:
        check_finite("depart_at", request.depart_at)
        if request.depart_at < 0:
            raise ServiceError(
                "bad_request", "depart_at", f"depart_at={request.depart_at} must be >= 0 (s since the Unix epoch)"
            )
    for name in ("vehicle", "profile"):
        value = getattr(request, name)
        if value is not None and not value.strip():
            raise ServiceError("bad_request", name, f"{name}={value!r} must not be empty")
    if request.reserve and request.vehicle is None:
        raise ServiceError("bad_request", "vehicle", "reserve=true needs the vehicle's id in vehicle")


def check_finite(field: str, value: float) -> None:
    """ServiceError(bad_request) naming ``field`` unless ``value`` is a finite number: the
    service's one finiteness check of wire numbers."""
    if not math.isfinite(value):
        raise ServiceError("bad_request", field, f"{field}={value!r} must be a finite number")


def check_request(
    request: PlanRequest,
    *,
    max_obstacles: int,
    max_polygon_points: int,
    max_timeout: float,
    max_request_id_chars: int | None = None,
) -> None:
    """Check limits and numbers before any planning; raises ServiceError(bad_request) naming the
    field and the limit (``max_request_id_chars``: None = no limit on the request id)."""
    if request.v != WIRE_VERSION:
        raise ServiceError(
            "bad_request", "v", f"unsupported wire version {request.v}; this service speaks {WIRE_VERSION}"
        )
    check_traffic(request)
    rid = request.request_id
    if rid is not None and max_request_id_chars is not None and len(rid) > max_request_id_chars:
        raise ServiceError(
            "bad_request",
            "request_id",
            f"request_id of {len(rid)} characters is over the limit max_request_id_chars={max_request_id_chars}",
        )
    vda = request.vda5050
    if vda is not None:
        _check_vda(vda)
        for name in ("order_update_id", "header_id"):
            value = getattr(vda, name)
            if value is not None and not 0 <= value <= MAX_UINT32:
                raise ServiceError(
                    "bad_request",
                    f"vda5050.{name}",
                    f"vda5050.{name}={value} is out of range: a VDA 5050 "
                    f"{'orderUpdateId' if name == 'order_update_id' else 'headerId'} is a uint32, 0 to {MAX_UINT32}",
                )
    if request.spacing is not None:
        check_finite("spacing", request.spacing)
        if not MIN_SPACING <= request.spacing <= MAX_SPACING:
            raise ServiceError(
                "bad_request",
                "spacing",
                f"spacing={request.spacing} must be between {MIN_SPACING} and {MAX_SPACING} metres",
            )
    for name in ("start", "goal"):
        target = getattr(request, name)
        if isinstance(target, Pose):
            for axis in ("x", "y", "theta"):
                check_finite(f"{name}.{axis}", getattr(target, axis))
        elif isinstance(target, Vda5050State):
            continue
        elif not isinstance(target, int) and not core_target(target):
            raise ServiceError("bad_request", name, f"{name}: empty station id")
    if request.timeout is not None:
        check_finite("timeout", request.timeout)
        if request.timeout <= 0:
            raise ServiceError("bad_request", "timeout", f"timeout={request.timeout} must be > 0 seconds")
        if request.timeout > max_timeout:
            raise ServiceError(
                "bad_request",
                "timeout",
                f"timeout={request.timeout} s is over the limit max_timeout={max_timeout} s",
            )
    check_obstacles(request.obstacles, max_obstacles=max_obstacles, max_polygon_points=max_polygon_points)


def _check_vda(vda) -> None:
    """The numbers of VDA 5050 options: a finite release value >= 0, a chord deviation >= 5 mm."""
    release = vda.release
    if release is not None:
        value = release.value
        if release.kind == "node" and (value is None or str(value) == ""):
            raise ServiceError("bad_request", "vda5050.release.value", "a node release needs the node id")
        if release.kind in ("distance", "time") and (
            not isinstance(value, int | float) or not math.isfinite(value) or value < 0
        ):
            raise ServiceError(
                "bad_request", "vda5050.release.value",
                f"vda5050.release.value={value!r}: a {release.kind} release needs a finite number >= 0",
            )
    n2n = vda.node_to_node
    if n2n is not None and (not math.isfinite(n2n) or n2n < 0.005):
        raise ServiceError(
            "bad_request", "vda5050.node_to_node", f"vda5050.node_to_node={n2n!r} must be a deviation >= 0.005 m"
        )
    ref = vda.continues
    if ref is not None:
        for name in ("order_update_id", "sequence_id"):
            value = getattr(ref, name)
            if not 0 <= value <= MAX_UINT32 - (1 if name == "order_update_id" else 0):
                raise ServiceError(
                    "bad_request", f"vda5050.continues.{name}", f"vda5050.continues.{name}={value} is out of range"
                )


def check_obstacles(obstacles: list[Obstacle], *, max_obstacles: int, max_polygon_points: int) -> None:
    """Check wire obstacles (a request's or a fleet state's): at most ``max_obstacles``, finite
    numbers, radii > 0, polygons of 3 to ``max_polygon_points`` points; raises
    ServiceError(bad_request) naming the field (``obstacles[i].radius``, ...) and the limit."""
    if len(obstacles) > max_obstacles:
        raise ServiceError(
            "bad_request",
            "obstacles",
            f"{len(obstacles)} obstacles is over the limit max_obstacles={max_obstacles}",
        )
    for i, obstacle in enumerate(obstacles):
        where = f"obstacles[{i}]"
        if isinstance(obstacle, CircleObstacle):
            for axis in ("x", "y", "radius"):
                check_finite(f"{where}.{axis}", getattr(obstacle, axis))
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
                check_finite(f"{where}.points[{j}]", px)
                check_finite(f"{where}.points[{j}]", py)


def core_target(target: WireTarget) -> Target:
    """The core form of a decoded wire target: a canonical station id (``13``, ``"13"`` and
    ``{"kind": "station", "id": "13"}`` -> ``"13"``) or an ``(x, y, theta)`` pose, heading
    wrapped into [-pi, pi]. No checks (a pose must be finite)."""
    if isinstance(target, Pose):
        return canonical_pose(target.x, target.y, target.theta)
    return station_id(target if isinstance(target, int | str) else target.id)  # type: ignore[union-attr]


def core_obstacles(obstacles: list[Obstacle]) -> Obstacles:
    """The core form of checked wire obstacles."""
    circles = tuple(
        (float(o.x), float(o.y), float(o.radius)) for o in obstacles if isinstance(o, CircleObstacle)
    )
    polygons = tuple(
        tuple((float(x), float(y)) for x, y in o.points) for o in obstacles if not isinstance(o, CircleObstacle)
    )
    return Obstacles(circles, polygons)


def reply_poses(reply: PlanReply) -> np.ndarray:
    """The planner's poses of an ok wire reply (a peer's shared plan) as an (N, 3) array (x, y,
    theta): its path columns, or its parts sampled at its spacing when it carries no poses."""
    path = reply.path
    if not path.x and reply.parts:
        rows, _ = sample_parts(reply.parts, reply.spacing)
        return np.asarray(rows, dtype=float).reshape(-1, 4)[:, :3]
    return np.array([path.x, path.y, path.theta], dtype=float).T.reshape(-1, 3)
