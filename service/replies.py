"""PlanReply from a core RouteResult or a CorridorError (what ``corridor plan --json`` prints and
what the service sends)."""

from __future__ import annotations

import math
from typing import Any, get_args

from corridor.schemas.wire import (
    ErrorCode,
    ErrorInfo,
    LegTiming,
    PathMetrics,
    PathPart,
    PathPose,
    PlanReply,
    Timing,
)

_CODES = frozenset(get_args(ErrorCode))


def _code(exc: Any) -> str:
    code = getattr(exc, "code", "internal")
    return code if code in _CODES else "internal"


def _plant_id(plant: Any) -> tuple[str, str]:
    if plant is None:
        return "", ""
    return str(getattr(plant, "id", None) or getattr(plant, "name", "")), str(getattr(plant, "version", ""))


def _finite(v: float) -> float:
    return float(v) if math.isfinite(v) else 0.0


def error_info(exc: BaseException) -> ErrorInfo:
    """ErrorInfo of an exception: CorridorError code, its message, the field at fault."""
    message = getattr(exc, "message", None)
    field = getattr(exc, "field", None)
    text = str(exc) if message is None else f"{field}={exc.value!r}: {message}" if field else message
    return ErrorInfo(code=_code(exc), message=text, field=None if field is None else str(field))


def reply_from_error(exc: BaseException, algorithm: str, plant: Any) -> PlanReply:
    """An error PlanReply for an exception raised by ``plan_route`` (bad input)."""
    pid, version = _plant_id(plant)
    return PlanReply(status="error", algorithm=algorithm, plant=pid, plant_version=version, error=error_info(exc))


def reply_from_route(result: Any, plant: Any) -> PlanReply:
    """A PlanReply for a RouteResult: the path, parts, metrics and timing, or the leg failure."""
    from corridor.core.path import path_metrics

    pid, version = _plant_id(plant)
    legs = [
        LegTiming(
            index=i,
            label=leg.label,
            time_ms=leg.time_ms,
            expansions=leg.expansions,
            status=leg.status,
            cached=leg.cached,
        )
        for i, leg in enumerate(result.legs)
    ]
    timing = Timing(total_ms=float(result.phases.get("total", 0.0)), phases=dict(result.phases), legs=legs)
    if not result.ok or result.path is None:
        err = result.error
        info = (
            error_info(err)
            if err is not None
            else ErrorInfo(code="no_path" if result.status != "timeout" else "timeout", message=result.status)
        )
        return PlanReply(
            status="error",
            algorithm=result.algorithm,
            plant=pid,
            plant_version=version,
            vehicle=result.vehicle,
            error=info,
            timing=timing,
        )
    poses = result.path.poses
    m = path_metrics(poses, result.checker)
    metrics = PathMetrics(
        length=_finite(m.length),
        cusps=int(m.cusps),
        max_curvature=_finite(m.max_curvature),
        heading_change=_finite(m.heading_change),
        min_clearance=_finite(m.min_clearance),
    )
    return PlanReply(
        status="ok",
        algorithm=result.algorithm,
        plant=pid,
        plant_version=version,
        vehicle=result.vehicle,
        path=[PathPose(float(p[0]), float(p[1]), float(p[2]), int(p[3])) for p in poses],
        parts=[PathPart(kind=p.kind, start=int(p.start), end=int(p.end), label=p.label) for p in result.path.parts],
        metrics=metrics,
        timing=timing,
    )
