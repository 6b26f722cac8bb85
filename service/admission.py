"""Plan admission for one plant: a plan query is decoded and checked (the adapter builds its
RouteRequest), answered from the cache, joined to an identical request in flight
(single-flight), or submitted to the worker pool under its client's fair share. Every path ends
in ``answer`` with one PlanOutcome, at most once per query (``PlanQuery.claim``), except the
cache-hit fast path: a payload answered before (``route_memo``) skips decoding and checks, and
its MessagePack hit is the pre-encoded reply (``hit_template``), counted and recorded the same.

Deadlines: the pool's timer answers a job ``timeout`` at its deadline, waiting or running; a
single-flight follower has its own timer entry. When a leader ends without a plan for a reason
of its own (its deadline, its queue place given to another client, a refused submit), followers
with time left are admitted again (one becomes the new leader); a plan or a planning error is
shared. Draining answers waiting jobs ``overloaded`` at once and running ones at the drain end.

Threads: ``on_plan`` runs on a Zenoh thread (short: no planning); ``_run`` on a worker thread;
``_stop`` and ``_follower_deadline`` on the timer thread (or the closing thread).
"""

from __future__ import annotations

import logging
import time
from typing import TYPE_CHECKING, Any

import msgspec

from corridor.core.request import RouteRequest
from corridor.schemas.wire import ErrorInfo, PlanRequest, RequestRecord, Timing

from .adapter import target_key
from .cache import CachedPlan, PlanKey
from .codec import ServiceError, decode_plan_request, detect_format, request_from_parameters
from .hit_template import HitTemplate, hit_template
from .plan_query import PlanQuery
from .replies import PlanOutcome, encode_outcome, request_record
from .route_memo import KnownPayload, RouteMemo, with_deadline
from .telemetry import phase_times
from .workers import Job, StopReason

if TYPE_CHECKING:
    from .lifecycle import PlanService
    from .plant_backend import PlantBackend
    from .queryables import PlantEndpoint

log = logging.getLogger("corridor.service")


def _ms(seconds: float) -> float:
    return seconds * 1000.0


def _phase_times(outcome: PlanOutcome) -> dict[str, float]:
    """The per-phase times of an encoded outcome, for the telemetry histograms."""
    timing = outcome.timing
    if timing is None:
        return {}
    return phase_times(timing.decode_ms, timing.encode_ms, timing.phases)


def plan_key(backend: PlantBackend, route: RouteRequest) -> PlanKey:
    """What makes two routes on ``backend``'s plant the same question for the plan cache."""
    return PlanKey(
        backend.id,
        backend.version,
        route.vehicle or backend.default_vehicle(),
        route.algorithm.value,
        target_key(route.start),
        target_key(route.goal),
        route.obstacles.key,
    )


class PlanAdmission:
    """Admits and answers the plan queries of one plant endpoint."""

    def __init__(self, service: PlanService, endpoint: PlantEndpoint) -> None:
        self.service = service
        self.endpoint = endpoint
        self.settings = service.settings
        self.routes = RouteMemo(service.settings, plan_key)

    # -- arrival -----------------------------------------------------------------------------
    def on_plan(self, query: Any) -> None:
        """The plan queryable's callback: never raises, every query gets one reply."""
        arrived = time.perf_counter()
        telemetry = self.endpoint.telemetry
        assert telemetry is not None
        telemetry.begin()
        zbytes, zencoding = query.payload, query.encoding
        payload = zbytes.to_bytes() if zbytes is not None else None
        encoding = str(zencoding) if zencoding is not None else None
        if payload:
            known = self.routes.known(payload, encoding, self.endpoint.backend)
            if known is not None and self.service.taking_plans:
                try:
                    self._known(query, known, arrived)  # a payload accepted before: no decoding, no checks
                    return
                except Exception:  # noqa: BLE001 - nothing was sent: answered the ordinary way below
                    log.exception("the cache-hit fast path failed on a plan query")
        parameters = "" if payload else str(query.parameters)
        pq = PlanQuery(query, detect_format(payload, encoding, parameters), arrived, time.time())
        self._guarded(pq, self._accept, pq, payload, encoding, parameters)

    def _known(self, query: Any, known: KnownPayload, arrived: float) -> None:
        """A remembered payload: a hit answered from its pre-encoded reply when it has one for
        the cached entry, else as any request from the cache lookup on."""
        request = known.request
        decoded = time.perf_counter()
        entry = self.service.cache.get(known.key) if self._caching(request) else None
        template = known.template
        if entry is not None and template is not None and template.entry is entry:
            self._template_hit(query, known, template, arrived, decoded)
            return
        pq = PlanQuery(query, known.fmt, arrived, time.time(), request=request, route=known.route, plan_key=known.key)
        pq.decode_ms = _ms(time.perf_counter() - arrived)
        if entry is not None:
            self._guarded(pq, self.answer, pq, PlanOutcome.planned(entry, "hit"))
            if known.fmt == "msgpack":
                try:
                    made = hit_template(entry, request, self.service.instance_id)
                except Exception:  # noqa: BLE001 - answered already; the next hit goes this way again
                    log.exception("building a cache-hit template failed")
                    made = None
                if made is not None:
                    self.routes.keep_template(known, made)
            return
        pq.route = with_deadline(known.route, arrived + known.timeout)
        self._guarded(pq, self._admit, pq, True)

    def _template_hit(
        self, query: Any, known: KnownPayload, template: HitTemplate, arrived: float, decoded: float
    ) -> None:
        """Answer a hit with its template's bytes: counted, replied, its record queued, as
        ``answer`` does for any reply (``decoded``: when the request was known)."""
        now = time.perf_counter()
        data = template.render(_ms(now - arrived), _ms(decoded - arrived))
        replied = time.perf_counter()
        telemetry = self.endpoint.telemetry
        assert telemetry is not None
        request = known.request
        telemetry.account(request.algorithm, "ok", "hit", _ms(replied - arrived))
        self.endpoint.reply_plan(query, data, "msgpack")
        decode_ms, encode_ms = _ms(decoded - arrived), _ms(replied - now)
        telemetry.add_phases(request.algorithm, phase_times(decode_ms, encode_ms, None))  # after the reply
        if telemetry.publishing:
            received_at = time.time() - (time.perf_counter() - arrived)
            telemetry.publish(
                lambda: self._template_record(known, template, arrived, received_at, decode_ms, encode_ms, replied)
            )

    def _template_record(
        self,
        known: KnownPayload,
        template: HitTemplate,
        arrived: float,
        received_at: float,
        decode_ms: float,
        encode_ms: float,
        replied: float,
    ) -> RequestRecord:
        """The RequestRecord of a template hit (built on the telemetry thread): the template's
        first record with this hit's timings."""
        first = template.record
        if first is not None:
            total_ms = _ms(replied - arrived)
            return msgspec.structs.replace(
                first, total_ms=total_ms, decode_ms=decode_ms, encode_ms=encode_ms, received_at=received_at
            )
        pq = PlanQuery(None, "msgpack", arrived, received_at, decode_ms, known.request, known.route, known.key)
        outcome = PlanOutcome.planned(template.entry, "hit")
        outcome.timing = Timing(decode_ms=decode_ms, encode_ms=encode_ms)
        outcome.replied = replied
        backend = self.endpoint.backend
        template.record = request_record(pq, outcome, backend.id, backend.version, self.service.instance_id)
        return template.record

    def _guarded(self, pq: PlanQuery, step: Any, *args: Any) -> None:
        """Run ``step(*args)``; a ServiceError or any other exception is answered as an error."""
        try:
            step(*args)
        except ServiceError as exc:
            self.fail(pq, exc.info())
        except Exception as exc:  # noqa: BLE001 - the service never dies on a request
            log.exception("internal error on a plan query")
            self.fail(pq, ErrorInfo(code="internal", message=f"{type(exc).__name__}: {exc}"))

    def _accept(self, pq: PlanQuery, payload: bytes | None, encoding: str | None, parameters: str) -> None:
        settings = self.settings
        service = self.service
        backend = self.endpoint.backend
        if payload is not None and len(payload) > settings.max_payload_bytes:
            raise ServiceError(
                "bad_request",
                "payload",
                f"payload of {len(payload)} bytes is over the limit max_payload_bytes={settings.max_payload_bytes}",
            )
        request = decode_plan_request(payload, pq.fmt) if payload else request_from_parameters(parameters)
        pq.request = request
        pq.route, pq.plan_key = self.routes.route(request, backend, pq.arrived)
        pq.decode_ms = _ms(time.perf_counter() - pq.arrived)
        if not self.service.taking_plans:
            raise ServiceError("overloaded", None, f"instance {service.instance_id} is {service.state}")
        if payload:
            self.routes.remember(payload, encoding, pq.fmt, request, pq.route, pq.arrived, pq.plan_key)
        self._admit(pq)

    def _caching(self, request: PlanRequest) -> bool:
        """The request may be answered from (and fill) the plan cache."""
        return request.use_cache and self.settings.cache_max_entries > 0

    def _admit(self, pq: PlanQuery, looked_up: bool = False) -> None:
        """Answer from the cache (unless it was ``looked_up`` already and missed), follow an
        identical request in flight, or submit a job."""
        service = self.service
        request, route = pq.request, pq.route
        assert request is not None and route is not None
        key = None
        if self._caching(request):
            key = pq.plan_key if pq.plan_key is not None else plan_key(self.endpoint.backend, route)
            entry = None if looked_up else service.cache.get(key)
            if entry is not None:
                self.answer(pq, PlanOutcome.planned(entry, "hit"))
                return
            if service.flights.join(key, pq):
                service.timer.schedule(pq.deadline, lambda: self._follower_deadline(pq))
                return
        job = Job(
            run=lambda waited: self._run(pq, key, waited),
            stop=lambda reason, waited, running: self._stop(pq, key, reason, waited, running),
            deadline=pq.deadline,
            client=pq.client,
        )
        refused = service.pool.submit(job)
        if refused is not None:
            self.fail(pq, ErrorInfo(code="overloaded", message=f"{refused}; retry later or ask another instance"))
            self._readmit_followers(key)

    def _readmit(self, pq: PlanQuery) -> None:
        """Admit a follower again whose leader ended without a plan for the leader's own reason."""
        if pq.answered:
            return
        if time.perf_counter() >= pq.deadline:
            self.fail(pq, self._timeout(time.perf_counter() - pq.arrived, "waiting for an identical request"))
            return
        try:
            if not self.service.taking_plans:
                raise ServiceError("overloaded", None, f"instance {self.service.instance_id} is {self.service.state}")
            self._admit(pq)
        except ServiceError as exc:
            self.fail(pq, exc.info())
        except Exception as exc:  # noqa: BLE001
            log.exception("internal error re-admitting a plan query")
            self.fail(pq, ErrorInfo(code="internal", message=f"{type(exc).__name__}: {exc}"))

    def _readmit_followers(self, key: PlanKey | None) -> None:
        if key is None:
            return
        for follower in sorted(self.service.flights.finish(key), key=lambda f: f.deadline, reverse=True):
            self._readmit(follower)

    def _follower_deadline(self, pq: PlanQuery) -> None:
        """On the timer thread: a follower's own deadline passed before its leader finished."""
        if not pq.answered:
            self.fail(pq, self._timeout(time.perf_counter() - pq.arrived, "waiting for an identical request"))

    @staticmethod
    def _timeout(seconds: float, doing: str) -> ErrorInfo:
        return ErrorInfo(
            code="timeout", field="timeout", message=f"the request's deadline passed after {seconds:.3f} s {doing}"
        )

    # -- on a worker -------------------------------------------------------------------------
    def _run(self, pq: PlanQuery, key: PlanKey | None, waited: float) -> None:
        started = time.perf_counter()
        endpoint = self.endpoint
        backend = endpoint.backend
        route, request = pq.route, pq.request
        assert route is not None and request is not None
        # under the plant's fleet state: its blocked zones and obstacles added (fleet_state)
        planning = endpoint.fleet.planning(route, endpoint.leg_cache if request.use_cache else None)
        try:
            reply = backend.plan(planning.route, planning.legs)
        except Exception as exc:  # noqa: BLE001
            log.exception("internal error while planning")
            reply = backend.error_reply(
                ErrorInfo(code="internal", message=f"{type(exc).__name__}: {exc}"), request.algorithm
            )
        plan_ms = _ms(time.perf_counter() - started)
        limit = self.settings.max_poses_per_reply
        if reply.status == "ok" and len(reply.path) > limit:
            reply = backend.error_reply(
                ErrorInfo(
                    code="bad_request",
                    field="path",
                    message=f"the path has {len(reply.path)} poses, over the limit max_poses_per_reply={limit}",
                ),
                request.algorithm,
            )
        if reply.status != "ok":
            assert reply.error is not None
            self.answer(pq, PlanOutcome.failed(reply, _ms(waited), plan_ms))
            self._answer_followers(key, None, reply.error)
            return
        # a plan computed while the fleet state changed is answered but not cached
        current = endpoint.fleet.seq == planning.seq
        entry = self.service.cache.put(key, reply, planning.under) if key is not None and current else None
        shared = entry is not None
        if entry is None:
            entry = CachedPlan(reply, 0)
        self.answer(pq, PlanOutcome.planned(entry, "miss" if key is not None else "off", _ms(waited), plan_ms))
        self._answer_followers(key, entry, None)
        if shared:
            assert key is not None
            endpoint.link.publish_plan(key, entry, planning.seq)

    def _stop(self, pq: PlanQuery, key: PlanKey | None, reason: StopReason, waited: float, running: bool) -> None:
        """A job ends without its own result (workers.StopReason). A running job's worker goes on
        (its result may still fill the cache and serve the followers); a waiting one is gone."""
        service = self.service
        if reason == "deadline":
            doing = "planning" if running else "waiting for a worker"
            self.fail(pq, self._timeout(time.perf_counter() - pq.arrived, doing), queue_ms=_ms(waited))
            if not running:
                self._readmit_followers(key)
            return
        if reason == "evicted":
            error = ErrorInfo(
                code="overloaded",
                message=f"client {pq.client!r} holds more than its share of the queue and another client "
                f"needed the place (queue_size={self.settings.queue_size}); retry later or ask another instance",
            )
            self.fail(pq, error, queue_ms=_ms(waited))
            self._readmit_followers(key)
            return
        if reason == "draining":
            message = f"instance {service.instance_id} is shutting down; retry another instance"
        else:
            message = f"instance {service.instance_id} shut down before the plan finished; retry another instance"
        error = ErrorInfo(code="overloaded", message=message)
        self.fail(pq, error, queue_ms=_ms(waited))
        self._answer_followers(key, None, error)

    def _answer_followers(self, key: PlanKey | None, entry: CachedPlan | None, error: ErrorInfo | None) -> None:
        if key is None:
            return
        if error is not None and error.code == "timeout":
            self._readmit_followers(key)  # the leader's deadline is not theirs
            return
        for follower in self.service.flights.finish(key):
            if entry is not None:
                self.answer(follower, PlanOutcome.planned(entry, "shared"))
            else:
                assert error is not None
                self.fail(follower, error)

    # -- answering ---------------------------------------------------------------------------
    def fail(self, pq: PlanQuery, error: ErrorInfo, *, queue_ms: float = 0.0) -> bool:
        """Answer ``pq`` with ``error`` (an error reply of this plant)."""
        reply = self.endpoint.backend.error_reply(error, pq.algorithm)
        return self.answer(pq, PlanOutcome.failed(reply, queue_ms))

    def answer(self, pq: PlanQuery, outcome: PlanOutcome) -> bool:
        """Reply once (counted in telemetry first), finalise the query, queue its record (built on
        the telemetry thread); False if the query was answered already."""
        service = self.service
        endpoint = self.endpoint
        if pq.answered:
            return False
        settings = service.settings
        deviations = (settings.vda_deviation_xy, settings.vda_deviation_theta)
        data = encode_outcome(pq, outcome, service.instance_id, deviations)
        if not pq.claim():
            return False
        telemetry = endpoint.telemetry
        assert telemetry is not None
        telemetry.account(
            pq.algorithm,
            outcome.status,
            outcome.cache,
            _ms(time.perf_counter() - pq.arrived),
            outcome.queue_ms,
            outcome.plan_ms,
            outcome.error_code,
        )
        endpoint.reply_plan(pq.query, data, pq.fmt)
        telemetry.add_phases(pq.algorithm, _phase_times(outcome))  # after the reply: off its latency
        backend = endpoint.backend
        telemetry.publish(lambda: request_record(pq, outcome, backend.id, backend.version, service.instance_id))
        return True
