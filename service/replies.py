"""Reply building. The core's RouteResult (or CorridorError) becomes a wire PlanReply in
``reply_from_route`` / ``reply_from_error`` (what ``corridor plan --json`` prints); an answered
plan query is one ``PlanOutcome``, from which ``encode_outcome`` builds the reply bytes and
``request_record`` the telemetry record."""

from __future__ import annotations

import math
import time
import uuid
from dataclasses import dataclass
from typing import Literal, get_args

import msgspec
import numpy as np

from corridor.core.errors import CorridorError
from corridor.core.hybrid_astar import PlanStatus
from corridor.core.part_geometry import PartGeometry as CorePartGeometry
from corridor.core.path import PathPart as CorePathPart
from corridor.core.path import path_metrics, step_lengths
from corridor.core.planners import LegRecord, RouteResult
from corridor.core.plant import Plant
from corridor.core.timing import SpeedLimits, part_timing
from corridor.schemas.vda5050 import DEFAULT_DEVIATION_THETA, DEFAULT_DEVIATION_XY, order_from_reply
from corridor.schemas.wire import (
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
    RequestRecord,
    SpeedPiece,
    Timing,
    Vda5050Request,
)

from .adapter import core_target, target_text
from .cache import CachedPlan
from .codec import encode
from .plan_query import PlanQuery

_CODES = frozenset(get_args(ErrorCode))
#: How a reply was produced: served from the cache, shared with an identical in-flight request,
#: planned (and cached), or planned with ``use_cache`` false. Error replies count as "miss".
CacheUse = Literal["hit", "shared", "miss", "off"]


def _ms(seconds: float) -> float:
    return seconds * 1000.0


def _finite(v: float) -> float:
    return float(v) if math.isfinite(v) else 0.0


# -- core -> wire --------------------------------------------------------------------------------


def error_info(exc: BaseException) -> ErrorInfo:
    """ErrorInfo of an exception: CorridorError code, its message, the field at fault."""
    if not isinstance(exc, CorridorError):
        return ErrorInfo(code="internal", message=str(exc))
    code = exc.code if exc.code in _CODES else "internal"
    text = f"{exc.field}={exc.value!r}: {exc.message}" if exc.field else exc.message
    return ErrorInfo(code=code, message=text, field=None if exc.field is None else str(exc.field))  # type: ignore[arg-type]


def status_code(status: PlanStatus) -> str:
    """The wire error code of a failed planning status."""
    return "timeout" if status is PlanStatus.TIMEOUT else "no_path"


def reply_from_error(exc: BaseException, algorithm: str, plant: Plant) -> PlanReply:
    """An error PlanReply for an exception raised by ``plan_route`` (bad input)."""
    return PlanReply(
        status="error", algorithm=str(algorithm), plant=plant.name, plant_version=plant.version, error=error_info(exc)
    )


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


def reply_from_route(result: RouteResult, plant: Plant) -> PlanReply:
    """A PlanReply for a RouteResult: the path, parts, metrics and timing, or the leg failure."""
    legs = [_leg_timing(i, leg) for i, leg in enumerate(result.legs)]
    timing = Timing(total_ms=float(result.phases.get("total", 0.0)), phases=dict(result.phases), legs=legs)
    algorithm = result.algorithm.value
    if not result.ok or result.path is None:
        err = result.error
        info = (
            error_info(err)
            if err is not None
            else ErrorInfo(code=status_code(result.status), message=result.status.value)  # type: ignore[arg-type]
        )
        return PlanReply(
            status="error",
            algorithm=algorithm,
            plant=plant.name,
            plant_version=plant.version,
            vehicle=result.vehicle,
            error=info,
            timing=timing,
        )
    poses = result.path.poses
    profile = plant.profile(result.vehicle)
    spacing = float(profile.params.path_spacing)
    parts = [wire_part(p, poses, profile.speeds) for p in result.path.parts]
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
        algorithm=algorithm,
        plant=plant.name,
        plant_version=plant.version,
        vehicle=result.vehicle,
        path=path_columns(poses, spacing),
        parts=parts,
        metrics=metrics,
        timing=timing,
        spacing=spacing,
        duration=float(sum(p.duration for p in parts)),
        alternative=None if result.algorithm.value == "hybrid_astar" else result.alternative,
    )


def path_columns(poses: np.ndarray, spacing: float) -> PathColumns:
    """The wire columns of (N, 4) poses sampled at ``spacing``."""
    return PathColumns(
        x=poses[:, 0].tolist(),
        y=poses[:, 1].tolist(),
        theta=poses[:, 2].tolist(),
        gear=poses[:, 3].astype(np.int64).tolist(),
        spacing=float(spacing),
    )


def wire_geometry(geometry: CorePartGeometry | None) -> PartGeometry | None:
    """The wire form of a part's exact geometry."""
    if geometry is None:
        return None
    return PartGeometry(
        start=geometry.start,
        motions=[Motion(m.curvature, m.length, m.gear) for m in geometry.motions],
        analytic_from=geometry.analytic_from,
        beziers=[
            BezierSegment(b.segment, b.from_node, b.to_node, [tuple(p) for p in b.control_points], b.gear, b.length)
            for b in geometry.beziers
        ],
    )


def wire_part(part: CorePathPart, poses: np.ndarray, speeds: SpeedLimits) -> PathPart:
    """The wire PathPart of a core part of ``poses`` (its length from its exact geometry, else
    measured on the poses from the joint with the previous part; its time profile on those poses)."""
    first = max(int(part.start) - 1, 0)
    timing = part_timing(poses[first : part.end], part.kind, speeds)
    length = part.geometry.length if part.geometry is not None else float(step_lengths(poses[first : part.end]).sum())
    return PathPart(
        kind=part.kind,  # type: ignore[arg-type]
        start=int(part.start),
        end=int(part.end),
        label=part.label,
        length=length,
        geometry=wire_geometry(part.geometry),
        duration=timing.duration,
        speeds=[SpeedPiece(length, speed) for length, speed in timing.pieces],
    )


# -- one answered plan query ---------------------------------------------------------------------


@dataclass
class PlanOutcome:
    """How one plan query is answered: a plan (``plan``) or an error reply (``failure``: its
    ``error`` set, with the planner's phases and legs when it planned), the cache use, and the
    service's timing. ``encode_outcome`` fills ``timing`` (exact, for the record) and ``replied``."""

    cache: CacheUse
    plan: CachedPlan | None = None
    failure: PlanReply | None = None
    queue_ms: float = 0.0
    plan_ms: float = 0.0
    timing: Timing | None = None
    replied: float = 0.0

    @classmethod
    def planned(cls, plan: CachedPlan, cache: CacheUse, queue_ms: float = 0.0, plan_ms: float = 0.0) -> PlanOutcome:
        """A successful answer."""
        return cls(cache, plan=plan, queue_ms=queue_ms, plan_ms=plan_ms)

    @classmethod
    def failed(cls, reply: PlanReply, queue_ms: float = 0.0, plan_ms: float = 0.0) -> PlanOutcome:
        """An error answer (``reply.error`` is set)."""
        assert reply.error is not None
        return cls("miss", failure=reply, queue_ms=queue_ms, plan_ms=plan_ms)

    @property
    def status(self) -> Literal["ok", "error"]:
        return "ok" if self.plan is not None else "error"

    @property
    def error(self) -> ErrorInfo | None:
        return self.failure.error if self.failure is not None else None

    @property
    def error_code(self) -> str | None:
        error = self.error
        return error.code if error is not None else None

    @property
    def poses(self) -> int:
        return len(self.plan.reply.path) if self.plan is not None else 0


def _timing(pq: PlanQuery, outcome: PlanOutcome, source: Timing | None) -> Timing:
    """The service's Timing of a reply: its queue wait and decoding, the planner's phases and legs
    (``source``; none for a reply it did not plan)."""
    return Timing(
        queue_ms=outcome.queue_ms,
        decode_ms=pq.decode_ms,
        phases=dict(source.phases) if source is not None else {},
        legs=list(source.legs) if source is not None else [],
    )


def vda_order(reply: PlanReply, options: Vda5050Request, request_id: str | None, deviations: tuple[float, float]):
    """The VDA 5050 order a request's ``vda5050`` options ask for, of an ok reply with geometry."""
    order_id = options.order_id or request_id or uuid.uuid4().hex
    return order_from_reply(
        reply,
        options.version,
        order_id=order_id,
        order_update_id=options.order_update_id,
        header_id=options.header_id,
        map_id=options.map_id,
        manufacturer=options.manufacturer,
        serial_number=options.serial_number,
        deviation_xy=deviations[0],
        deviation_theta=deviations[1],
    )


def encode_outcome(
    pq: PlanQuery,
    outcome: PlanOutcome,
    instance: str,
    deviations: tuple[float, float] = (DEFAULT_DEVIATION_XY, DEFAULT_DEVIATION_THETA),
) -> bytes:
    """The reply bytes of ``outcome`` in the query's format. A plan's heavy parts are encoded once
    per cached plan and format; its reply cannot hold its own encoding time, so it reports the
    path's (and the shell's previous) encoding, while ``outcome.timing`` gets the exact figure."""
    if outcome.plan is None:
        return _encode_failure(pq, outcome, instance)
    entry = outcome.plan
    cache = outcome.cache
    computed = cache == "miss" or cache == "off"
    timing = _timing(pq, outcome, entry.reply.timing if computed else None)
    t0 = time.perf_counter()
    request = pq.request
    order = None
    if request is None:
        poses, spacing = "none", None
    else:
        poses, spacing = request.poses, request.spacing
        if request.vda5050 is not None:
            order = vda_order(entry.reply, request.vda5050, request.request_id, deviations)
    shell = entry.reply_for(
        pq.fmt,
        poses,
        spacing,
        vda5050_order=order,
        cache_hit=not computed,
        shared=cache == "shared",
        request_id=pq.request_id,
        instance=instance,
        timing=timing,
    )
    t1 = time.perf_counter()
    timing.encode_ms = _ms(t1 - t0) + entry.shell_ms
    timing.total_ms = _ms(t1 - pq.arrived)
    data = encode(shell, pq.fmt)
    t2 = time.perf_counter()
    entry.shell_ms = _ms(t2 - t1)
    timing.encode_ms = _ms(t2 - t0)  # the record's exact figure (the reply is encoded already)
    outcome.timing = timing
    outcome.replied = t2
    return data


def _encode_failure(pq: PlanQuery, outcome: PlanOutcome, instance: str) -> bytes:
    base = outcome.failure
    assert base is not None
    timing = _timing(pq, outcome, base.timing)
    reply = msgspec.structs.replace(base, request_id=pq.request_id, instance=instance, timing=timing)
    t0 = time.perf_counter()
    timing.total_ms = _ms(t0 - pq.arrived)
    data = encode(reply, pq.fmt)
    t1 = time.perf_counter()
    timing.encode_ms = _ms(t1 - t0)  # after encoding: the record's figure only
    outcome.timing = timing
    outcome.replied = t1
    return data


def request_record(pq: PlanQuery, outcome: PlanOutcome, plant: str, plant_version: str, instance: str) -> RequestRecord:
    """The RequestRecord of an answered plan query (after ``encode_outcome``); built on the
    telemetry thread."""
    timing = outcome.timing or Timing()
    request = pq.request
    return RequestRecord(
        plant=plant,
        algorithm=pq.algorithm,
        status=outcome.status,
        cache=outcome.cache,
        total_ms=_ms(outcome.replied - pq.arrived),
        plant_version=plant_version,
        instance=instance,
        request_id=pq.request_id,
        vehicle=(pq.route.vehicle or "") if pq.route is not None else "",
        start=target_text(core_target(request.start)) if request is not None else "",
        goal=target_text(core_target(request.goal)) if request is not None else "",
        error_code=outcome.error_code,
        queue_ms=timing.queue_ms,
        decode_ms=timing.decode_ms,
        encode_ms=timing.encode_ms,
        plan_ms=outcome.plan_ms,
        phases=timing.phases,
        legs=timing.legs,
        poses=outcome.poses,
        format=pq.fmt,
        received_at=pq.received_at,
    )
