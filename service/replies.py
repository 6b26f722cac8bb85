"""Reply building: the one place where the core's results become wire replies.

- A plan: ``plan_reply`` runs one plan (``PlantBackend.plan`` returns the core's RouteResult) and
  gives its reply and the planner's poses; ``reply_from_route`` / ``reply_from_error`` build the
  PlanReply of a RouteResult or CorridorError (what ``corridor plan --json`` prints),
  ``error_reply`` every other error PlanReply of a plant.
- The static replies of a plant: ``stations_reply``, ``summary_reply`` (``static_reply``).

``outcome`` answers one plan query with these replies (per-request fields, bytes, record).
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from pathlib import Path
from typing import get_args

import numpy as np

from corridor.core.errors import CorridorError
from corridor.core.part_geometry import PartGeometry as CorePartGeometry
from corridor.core.path import PathPart as CorePathPart
from corridor.core.path import step_lengths
from corridor.core.planners import LegRecord, RouteResult
from corridor.core.plant import Plant, VehicleProfile
from corridor.core.request import Target
from corridor.core.search import PlanStatus
from corridor.core.timing import SpeedLimits, part_timing
from corridor.schemas.wire import (
    ALGORITHMS,
    BezierSegment,
    ErrorCode,
    ErrorInfo,
    LegTiming,
    Motion,
    PartGeometry,
    PathColumns,
    PathMetrics,
    PathPart,
    PlanReply,
    PlanRequest,
    PlantSummary,
    SpeedPiece,
    StationInfo,
    StationsReply,
    Timing,
    VehicleInfo,
)

from .lane_widths import plant_segment_widths
from .path_measures import Measures
from .reply_parts import KeptParts, reply_parts

log = logging.getLogger("corridor.service")

_CODES = frozenset(get_args(ErrorCode))


# -- core -> wire: a plan --------------------------------------------------------------------------


def error_info(exc: BaseException) -> ErrorInfo:
    """ErrorInfo of an exception: CorridorError code, its message, the field at fault."""
    if not isinstance(exc, CorridorError):
        return ErrorInfo(code="internal", message=str(exc))
    code = exc.code if exc.code in _CODES else "internal"
    text = f"{exc.field}={exc.value!r}: {exc.message}" if exc.field else exc.message
    reason = getattr(exc, "reason", None)  # NoPathError, PlanTimeoutError
    return ErrorInfo(code=code, message=text, field=None if exc.field is None else str(exc.field),  # type: ignore[arg-type]
                     reason=reason)  # type: ignore[arg-type]


def internal_error(exc: BaseException) -> ErrorInfo:
    """The ErrorInfo of an exception the service did not expect: code ``internal``, its type and text."""
    return ErrorInfo(code="internal", message=f"{type(exc).__name__}: {exc}")


def status_code(status: PlanStatus) -> str:
    """The wire error code of a failed planning status."""
    return "timeout" if status is PlanStatus.TIMEOUT else "no_path"


def vehicle_fields(request: PlanRequest | None, profile: str) -> dict[str, str]:
    """A reply's ``vehicle`` and ``profile``: the request's vehicle id (the profile when it gave
    none, as before the id existed, so old readers keep reading the profile there) and the
    profile planned for."""
    vehicle = request.vehicle if request is not None and request.vehicle is not None else profile
    return {"vehicle": vehicle, "profile": profile}


def error_reply(error: ErrorInfo, algorithm: str, plant: Plant, **fields: object) -> PlanReply:
    """An error PlanReply of ``plant`` (with more reply ``fields``, e.g. the planner's timing;
    ``profile`` defaults to a given ``vehicle``, the profile)."""
    if "vehicle" in fields and "profile" not in fields:
        fields["profile"] = fields["vehicle"]
    return PlanReply(
        status="error", algorithm=str(algorithm), plant=plant.name, plant_version=plant.version, error=error, **fields
    )  # type: ignore[arg-type]


def reply_from_error(exc: BaseException, algorithm: str, plant: Plant) -> PlanReply:
    """An error PlanReply for an exception raised by ``plan_route`` (bad input)."""
    return error_reply(error_info(exc), algorithm, plant)


def _leg_timing(index: int, leg: LegRecord) -> LegTiming:
    return LegTiming(
        index=index,
        label=leg.label,
        time_ms=leg.time_ms,
        expansions=leg.expansions,
        status=leg.status.value,
        cached=leg.cached,
        prepared=leg.prepared,
    )


def reply_from_route(
    result: RouteResult, plant: Plant, max_poses: int | None = None, columns: bool = True
) -> PlanReply:
    """A PlanReply for a RouteResult: the path, parts, metrics and timing, or the leg failure; a
    path of more than ``max_poses`` poses is the error ``bad_request`` naming ``path``. Without
    ``columns`` its ``path`` is empty (``path_columns`` of the planner's poses when needed: a
    reply that sends no poses and is not kept)."""
    algorithm = result.algorithm.value
    path = result.path
    if max_poses is not None and result.ok and path is not None and len(path.poses) > max_poses:
        message = f"the path has {len(path.poses)} poses, over the limit max_poses_per_reply={max_poses}"
        return error_reply(ErrorInfo(code="bad_request", field="path", message=message), algorithm, plant)
    legs = [_leg_timing(i, leg) for i, leg in enumerate(result.legs)]
    timing = Timing(total_ms=float(result.phases.get("total", 0.0)), phases=dict(result.phases), legs=legs)
    if not result.ok or path is None:
        err = result.error
        info = (
            error_info(err)
            if err is not None
            else ErrorInfo(code=status_code(result.status), message=result.status.value)  # type: ignore[arg-type]
        )
        return error_reply(info, algorithm, plant, vehicle=result.vehicle, timing=timing)
    poses = path.poses
    profile = plant.profile(result.vehicle)
    spacing = float(profile.params.path_spacing)
    speeds = profile.speeds
    prepared = {leg.label for leg in result.legs if leg.prepared}
    checker = result.checker

    def widths(segment: str) -> tuple[float, float] | None:
        if segment not in plant.segments or checker is None:
            return None
        return plant_segment_widths(plant, result.vehicle, segment, checker)

    # metrics by parts (``reply_parts``): a fixed part's measures and clearance are kept with it
    parts, clearance, m = reply_parts(path.parts, poses, plant, profile, checker,
                                      lambda part, rows: wire_part(part, rows, speeds, None, widths), prepared)
    summary = parts.summary if isinstance(parts, KeptParts) else None
    if summary is None:  # a kept path's metrics and duration are made once, with its parts
        summary = _summary(parts, clearance, m)
        if isinstance(parts, KeptParts):
            parts.summary = summary
    metrics, duration = summary  # type: ignore[misc]
    return PlanReply(
        status="ok",
        algorithm=algorithm,
        plant=plant.name,
        plant_version=plant.version,
        vehicle=result.vehicle,
        profile=result.vehicle,
        path=path_columns(poses, spacing) if columns else PathColumns(),
        parts=parts,
        metrics=metrics,
        timing=timing,
        spacing=spacing,
        duration=duration,
        alternative=None if result.algorithm.value == "hybrid_astar" else result.alternative,
    )


def _summary(parts: list[PathPart], clearance: float, m: Measures) -> tuple[PathMetrics, float]:
    """A reply's metrics (its path's measures and clearance, a non-finite value sent as 0) and
    duration (its parts')."""
    measured = {"length": m.length, "max_curvature": m.max_curvature, "heading_change": m.heading_change,
                "min_clearance": float(clearance)}
    metrics = PathMetrics(cusps=int(m.cusps), **{k: v if math.isfinite(v) else 0.0 for k, v in measured.items()})
    return metrics, float(sum(p.duration for p in parts))


def plan_reply(
    plant: Plant, algorithm: str, plan: Callable[[], RouteResult], max_poses: int | None = None,
    marks: dict[str, float] | None = None, columns: bool = True,
) -> tuple[PlanReply, np.ndarray | None]:
    """The reply to one plan (``plan()``, e.g. ``PlantBackend.plan``; input the core refuses,
    a CorridorError, is an error reply of ``algorithm``) and, for an ok reply, the planner's
    poses of its path (what the plan cache keeps for invalidation; else None). ``marks`` gets
    the ``perf_counter`` times ``plan_start``, ``plan_end`` and ``reply_end`` (the reply built);
    ``columns`` as in ``reply_from_route``."""
    started = time.perf_counter()
    try:
        result = plan()
    except CorridorError as exc:
        reply, poses = reply_from_error(exc, algorithm, plant), None
        planned = time.perf_counter()
    else:
        planned = time.perf_counter()
        reply = reply_from_route(result, plant, max_poses, columns)
        poses = result.path.poses if reply.status == "ok" and result.path is not None else None
    if marks is not None:
        marks.update(plan_start=started, plan_end=planned, reply_end=time.perf_counter())
    return reply, poses


def path_columns(poses: np.ndarray, spacing: float) -> PathColumns:
    """The wire columns of (N, 4) poses sampled at ``spacing``."""
    x, y, theta = poses[:, :3].T.tolist()  # one conversion for the three float columns
    return PathColumns(x=x, y=y, theta=theta, gear=poses[:, 3].astype(np.int64).tolist(), spacing=float(spacing))


def wire_geometry(geometry: CorePartGeometry | None, widths: Callable[[str], tuple[float, float]] | None = None
                  ) -> PartGeometry | None:
    """The wire form of a part's exact geometry; ``widths`` gives a segment's (left, right)
    corridor widths (``lane_widths``; None: not sent)."""
    if geometry is None:
        return None
    return PartGeometry(
        start=geometry.start,
        motions=[Motion(m.curvature, m.length, m.gear) for m in geometry.motions],
        analytic_from=geometry.analytic_from,
        beziers=[
            BezierSegment(b.segment, b.from_node, b.to_node, [tuple(p) for p in b.control_points], b.gear, b.length,
                          widths(b.segment) if widths is not None else None)
            for b in geometry.beziers
        ],
    )


def wire_part(
    part: CorePathPart,
    poses: np.ndarray,
    speeds: SpeedLimits,
    steps: tuple[np.ndarray, np.ndarray] | None = None,
    widths: Callable[[str], tuple[float, float] | None] | None = None,
) -> PathPart:
    """The wire PathPart of a core part of ``poses`` (its length from its exact geometry, else
    measured on the poses from the joint with the previous part; its time profile on those poses);
    ``steps``: ``path_steps(poses)`` when known (the same values)."""
    first = max(int(part.start) - 1, 0)
    end = int(part.end)
    mine = None if steps is None else (steps[0][first : end - 1], steps[1][first : end - 1])
    timing = part_timing(poses[first:end], part.kind, speeds, mine)
    length = part.geometry.length if part.geometry is not None else float(step_lengths(poses[first:end]).sum())
    return PathPart(
        kind=part.kind,  # type: ignore[arg-type]
        start=int(part.start),
        end=int(part.end),
        label=part.label,
        length=length,
        geometry=wire_geometry(part.geometry, widths),
        duration=timing.duration,
        speeds=[SpeedPiece(length, speed) for length, speed in timing.pieces],
    )


# -- core -> wire: the static replies of a plant ----------------------------------------------------


def stations_reply(plant: Plant) -> StationsReply:
    """The stations with their docking poses."""
    stations = [
        StationInfo(
            id=station.id,
            x=float(station.pose[0]),
            y=float(station.pose[1]),
            theta=float(station.pose[2]),
            name=station.name or "",
            zone=station.zone or "",
            node=station.node,
        )
        for station in plant.stations.values()
    ]
    return StationsReply(status="ok", plant=plant.name, plant_version=plant.version, stations=stations)


def summary_reply(plant: Plant, source: str | None = None) -> PlantSummary:
    """What is loaded (from the file ``source``): grid size and origin, vehicle profiles, counts,
    version."""
    grid = plant.grid
    rows, cols = (int(n) for n in grid.occupied.shape)
    resolution = float(grid.resolution)
    return PlantSummary(
        status="ok",
        plant=plant.name,
        plant_version=plant.version,
        name=plant.name,
        source=Path(source).name if source else plant.name,  # never the server's file path
        resolution=resolution,
        rows=rows,
        cols=cols,
        origin=(float(grid.origin_x), float(grid.origin_y), float(grid.origin_yaw)),
        width_m=cols * resolution,
        height_m=rows * resolution,
        vehicles=[_vehicle_info(profile) for profile in plant.profiles.values()],
        default_vehicle=plant.default_vehicle,
        stations=len(plant.stations),
        zones=len(plant.zones),
        algorithms=list(ALGORITHMS),
    )


def _vehicle_info(profile: VehicleProfile) -> VehicleInfo:
    vehicle = profile.vehicle
    return VehicleInfo(
        name=profile.name,
        footprint=[(float(p[0]), float(p[1])) for p in vehicle.footprint],
        min_turning_radius=float(vehicle.min_turning_radius),
        allow_reverse=bool(vehicle.allow_reverse),
        padding=float(vehicle.padding),
    )


def static_reply(name: str, plant: Plant, source: str | None = None) -> StationsReply | PlantSummary:
    """The reply of the ``stations`` or the ``plant`` queryable; an ``internal`` error reply of
    that kind when building it fails."""
    try:
        return stations_reply(plant) if name == "stations" else summary_reply(plant, source)
    except Exception as exc:  # noqa: BLE001
        log.exception("building the %s reply failed", name)
        kind = StationsReply if name == "stations" else PlantSummary
        return kind(status="error", error=ErrorInfo(code="internal", message=str(exc)))


def target_text(target: Target) -> str:
    """A short human form of a core target for telemetry records."""
    if isinstance(target, str):
        return target
    x, y, theta = target
    return f"{x:.3f},{y:.3f},{theta:.4f}"
