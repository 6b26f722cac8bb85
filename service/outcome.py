"""One answered plan query: a ``PlanOutcome`` (a plan from the cache or just planned, or an
error reply), from which ``encode_outcome`` builds the reply bytes in the query's format (the
cached reply with this request's fields: poses, VDA 5050 order, request id, instance, timing)
and ``request_record`` the telemetry record. The replies themselves are built in ``replies``."""

from __future__ import annotations

import logging
import re
import time
from dataclasses import dataclass
from typing import Literal

import msgspec

from corridor.schemas.vda5050 import OrderRef, order_from_reply, update_order
from corridor.schemas.vda5050_release import Release
from corridor.schemas.wire import ErrorInfo, PlanReply, RequestRecord, Timing, Vda5050Request

from .cache import CachedPlan
from .codec import encode
from .plan_query import PlanQuery
from .replies import target_text, vehicle_fields
from .traffic.timed import TimedFields, timed_shell
from .vda_settings import VdaSettings

log = logging.getLogger("corridor.service")

#: How a reply was produced: served from the cache, shared with an identical in-flight request,
#: planned (and cached), or planned with ``use_cache`` false. Error replies count as "miss".
CacheUse = Literal["hit", "shared", "miss", "off"]
#: The service's timing of a reply as its RequestRecord carries it.
_RECORD_TIMING = ("queue_ms", "decode_ms", "encode_ms", "phases", "legs")
#: The service's phases of a planned reply in ``timing.phases``, besides the planner's (all inside
#: its ``total``) and ``total`` itself, in the order they happen (docs/wire.md, *Timing*).
SERVICE_PHASES = ("admit", "dispatch", "reply_build", "cache_store", "hand_back", "reply_fields")


def _ms(seconds: float) -> float:
    return seconds * 1000.0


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
    service: dict[str, float] | None = None  # the service's phases on the worker (``SERVICE_PHASES``), ms
    ready: float = 0.0  # perf_counter when the worker handed the outcome back (0: not planned here)
    timed: TimedFields | None = None  # a reserved plan's schedule (a timed request without: free-running)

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
        if self.plan is None:
            return 0
        return len(self.plan.reply.path) or len(self.plan.path_poses)  # a reply built without columns


def _timing(pq: PlanQuery, outcome: PlanOutcome, source: Timing | None) -> Timing:
    """The service's Timing of a reply: its queue wait and decoding, the planner's phases and legs
    (``source``; none for a reply it did not plan) and the service's own phases around them."""
    phases = dict(source.phases) if source is not None else {}
    if outcome.service:
        phases.update(outcome.service)
    return Timing(
        queue_ms=outcome.queue_ms,
        decode_ms=pq.decode_ms,
        phases=phases,
        legs=list(source.legs) if source is not None else [],
    )


def vda_order(reply: PlanReply, options: Vda5050Request, request_id: str | None, settings: VdaSettings,
              first_wait: float | None = None):
    """The VDA 5050 order (or, continuing a driving order, the update) a request's ``vda5050``
    options ask for, of an ok reply with geometry; a ValueError when the options do not fit the
    plan (a release node it does not pass, an update it does not stitch to). ``first_wait``: the
    drive time (s) of a timed plan's first wait; unless the options release less than all, the
    base then ends at the last node the vehicle reaches by then, without waiting (issue 25)."""
    release = None if options.release is None else Release(options.release.kind, options.release.value)
    if first_wait is not None and (release is None or release.kind == "all"):
        release = Release("time", first_wait)
    common = dict(
        release=release,
        map_id=options.map_id,
        deviation_xy=settings.deviation_xy,
        deviation_theta=settings.deviation_theta,
        node_to_node=options.node_to_node if options.node_to_node is not None else settings.node_to_node,
        chord_free=settings.chord_free,
    )
    driving: dict | OrderRef | None = options.driving_order
    if options.continues is not None:
        c = options.continues
        driving = OrderRef(c.order_id, c.order_update_id, c.node_id, c.sequence_id, c.x, c.y)
    if driving is not None:  # an update: serialNumber, manufacturer and version of the driving order
        ref = driving if isinstance(driving, OrderRef) else OrderRef.of(driving)
        serial = options.serial_number if options.serial_number is not None else ref.serial_number
        serial = serial if serial is not None else settings.serial_number
        manufacturer = options.manufacturer if options.manufacturer is not None else ref.manufacturer
        header = options.header_id
        if header is None:  # the instance's next, past the driving order's own (another instance may have sent it)
            header = settings.header_ids.next(serial)
            if ref.header_id is not None and header <= ref.header_id:
                header = settings.header_ids.after(serial, ref.header_id)
        return update_order(ref, reply, version=options.version or ref.version, header_id=header,
                            manufacturer=manufacturer or settings.manufacturer, serial_number=serial, **common)
    serial = options.serial_number if options.serial_number is not None else settings.serial_number
    return order_from_reply(
        reply,
        options.version or "2.1.0",
        order_id=options.order_id or request_id or None,
        order_update_id=options.order_update_id,
        manufacturer=options.manufacturer if options.manufacturer is not None else settings.manufacturer,
        serial_number=serial,
        header_id=options.header_id if options.header_id is not None else settings.header_ids.next(serial),
        **common,
    )


def encode_outcome(
    pq: PlanQuery,
    outcome: PlanOutcome,
    instance: str,
    vda: VdaSettings | None = None,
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
    if outcome.ready:
        timing.phases["hand_back"] = _ms(t0 - outcome.ready)
    request = pq.request
    order = None
    fields = timed_fields(pq, outcome)
    first_wait = fields.waits[0].drive_s if fields is not None and fields.waits else None
    if request is None:
        poses, spacing = "none", None
    else:
        poses, spacing = request.poses, request.spacing
        if request.vda5050 is not None:
            try:
                order = vda_order(entry.reply, request.vda5050, request.request_id, vda or VdaSettings(), first_wait)
            except ValueError as exc:  # the options do not fit this plan: an error reply naming the option
                return _encode_failure(pq, _order_failure(outcome, entry.reply, exc), instance)
            except Exception as exc:  # noqa: BLE001 - a fault building the order still gets a reply
                log.exception("building the VDA 5050 order failed")
                failed = ValueError(f"the order could not be built from this plan ({type(exc).__name__}: {exc})")
                return _encode_failure(pq, _order_failure(outcome, entry.reply, failed), instance)
    per_request = dict(vda5050_order=order, cache_hit=not computed, shared=cache == "shared",
                       request_id=pq.request_id, instance=instance, timing=timing,
                       **vehicle_fields(request, entry.reply.profile or entry.reply.vehicle))
    if fields is not None:
        shell = timed_shell(entry, fields, poses, spacing, **per_request)
    else:
        shell = entry.reply_for(pq.fmt, poses, spacing, **per_request)
    t1 = time.perf_counter()
    if outcome.ready:
        timing.phases["reply_fields"] = _ms(t1 - t0)
    timing.encode_ms = _ms(t1 - t0) + entry.shell_ms
    timing.total_ms = _ms(t1 - pq.arrived)
    data = encode(shell, pq.fmt)
    t2 = time.perf_counter()
    entry.shell_ms = _ms(t2 - t1)
    timing.encode_ms = _ms(t2 - t0)  # the record's exact figure (the reply is encoded already)
    outcome.timing = timing
    outcome.replied = t2
    return data


def timed_fields(pq: PlanQuery, outcome: PlanOutcome) -> TimedFields | None:
    """How the reply of a timed request is timed: the reserved schedule, else free-running from
    its ``depart_at`` (default: when it arrived); None for an untimed request."""
    if outcome.timed is not None:
        return outcome.timed
    request = pq.request
    if request is None or (request.depart_at is None and not request.reserve):
        return None
    return TimedFields(request.depart_at if request.depart_at is not None else pq.received_at)


def _order_failure(outcome: PlanOutcome, reply: PlanReply, exc: ValueError) -> PlanOutcome:
    """``outcome`` turned into the bad_request error of VDA 5050 options that do not fit the plan
    (the message starts with the option's name, e.g. ``release.value=...``)."""
    text = str(exc)
    name = re.match(r"[A-Za-z_.]*", text).group(0).rstrip(".")  # type: ignore[union-attr]
    if name.split(".", 1)[0] not in Vda5050Request.__struct_fields__:  # not an option's name: the options
        name = ""
    error = ErrorInfo(code="bad_request", message=f"vda5050: {text}", field=f"vda5050.{name}" if name else "vda5050")
    failed = PlanReply(status="error", algorithm=reply.algorithm, plant=reply.plant, plant_version=reply.plant_version,
                       vehicle=reply.vehicle, error=error, timing=reply.timing)
    outcome.plan, outcome.failure = None, failed
    return outcome


def _encode_failure(pq: PlanQuery, outcome: PlanOutcome, instance: str) -> bytes:
    base = outcome.failure
    assert base is not None
    timing = _timing(pq, outcome, base.timing)
    t0 = time.perf_counter()
    if outcome.ready:
        timing.phases["hand_back"] = _ms(t0 - outcome.ready)
    reply = msgspec.structs.replace(base, request_id=pq.request_id, instance=instance, timing=timing,
                                    **vehicle_fields(pq.request, base.profile or base.vehicle))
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
    route = pq.route  # the core targets of an accepted request (none for a refused one)
    return RequestRecord(
        plant=plant,
        algorithm=pq.algorithm,
        status=outcome.status,
        cache=outcome.cache,
        total_ms=_ms(outcome.replied - pq.arrived),
        plant_version=plant_version,
        instance=instance,
        request_id=pq.request_id,
        vehicle=(route.vehicle or "") if route is not None else "",
        start=target_text(route.start) if route is not None else "",
        goal=target_text(route.goal) if route is not None else "",
        error_code=outcome.error_code,
        plan_ms=outcome.plan_ms,
        poses=outcome.poses,
        format=pq.fmt,
        received_at=pq.received_at,
        **{name: getattr(timing, name) for name in _RECORD_TIMING},
    )
