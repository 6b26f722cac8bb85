"""Plan admission for one plant: a plan query is decoded and checked (the adapter builds its
RouteRequest), answered from the cache, joined to an identical request in flight
(single-flight), or submitted to the worker pool; the job plans, or expires when its deadline
passed in the queue. Every path ends in ``answer`` with one PlanOutcome.

Threads: ``on_plan`` runs on a Zenoh thread (short: no planning); ``_run`` and ``_expire`` on a
worker thread.
"""

from __future__ import annotations

import logging
import time
from typing import TYPE_CHECKING, Any

from corridor.core.request import RouteRequest
from corridor.schemas.wire import ErrorInfo

from .adapter import route_request, target_key
from .cache import CachedPlan, PlanKey
from .codec import ServiceError, decode_plan_request, detect_format, request_from_parameters
from .plan_query import PlanQuery
from .replies import PlanOutcome, encode_outcome, request_record
from .workers import Job

if TYPE_CHECKING:
    from .lifecycle import PlanService
    from .plant_backend import PlantBackend
    from .queryables import PlantEndpoint

log = logging.getLogger("corridor.service")


def _ms(seconds: float) -> float:
    return seconds * 1000.0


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

    # -- arrival -----------------------------------------------------------------------------
    def on_plan(self, query: Any) -> None:
        """The plan queryable's callback: never raises, every query gets one reply."""
        arrived = time.perf_counter()
        telemetry = self.endpoint.telemetry
        assert telemetry is not None
        telemetry.begin()
        payload = query.payload.to_bytes() if query.payload is not None else None
        encoding = str(query.encoding) if query.encoding is not None else None
        parameters = "" if payload else str(query.parameters)
        pq = PlanQuery(query, detect_format(payload, encoding, parameters), arrived, time.time())
        try:
            self._accept(pq, payload, parameters)
        except ServiceError as exc:
            self.fail(pq, exc.info())
        except Exception as exc:  # noqa: BLE001 - the service never dies on a request
            log.exception("internal error on a plan query")
            self.fail(pq, ErrorInfo(code="internal", message=f"{type(exc).__name__}: {exc}"))

    def _accept(self, pq: PlanQuery, payload: bytes | None, parameters: str) -> None:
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
        pq.route = route_request(request, backend, settings, pq.arrived)
        pq.decode_ms = _ms(time.perf_counter() - pq.arrived)
        if service.state != "serving":
            raise ServiceError("overloaded", None, f"instance {service.instance_id} is {service.state}")
        key = None
        if request.use_cache and settings.cache_max_entries > 0:
            key = plan_key(backend, pq.route)
            entry = service.cache.get(key)
            if entry is not None:
                self.answer(pq, PlanOutcome.planned(entry, "hit"))
                return
            if service.flights.join(key, pq):
                return
        job = Job(
            run=lambda waited: self._run(pq, key, waited),
            expire=lambda waited: self._expire(pq, key, waited),
            deadline=pq.deadline,
            enqueued_at=time.perf_counter(),
        )
        if not service.pool.submit(job):
            error = ServiceError(
                "overloaded",
                None,
                f"{service.pool.depth} plan requests already wait (queue_size={settings.queue_size}); "
                "retry later or ask another instance",
            ).info()
            self.fail(pq, error)
            self._answer_followers(key, None, error)

    # -- on a worker -------------------------------------------------------------------------
    def _run(self, pq: PlanQuery, key: PlanKey | None, waited: float) -> None:
        started = time.perf_counter()
        backend = self.endpoint.backend
        route, request = pq.route, pq.request
        assert route is not None and request is not None
        try:
            reply = backend.plan(route, self.endpoint.leg_cache if request.use_cache else None)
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
        entry = self.service.cache.put(key, reply) if key is not None else None
        if entry is None:
            entry = CachedPlan(reply, 0)
        self.answer(pq, PlanOutcome.planned(entry, "miss" if key is not None else "off", _ms(waited), plan_ms))
        self._answer_followers(key, entry, None)

    def _expire(self, pq: PlanQuery, key: PlanKey | None, waited: float) -> None:
        if self.service.state == "serving":
            error = ErrorInfo(
                code="timeout",
                field="timeout",
                message=f"the request's deadline passed after {waited:.3f} s waiting for a worker",
            )
        else:
            error = ErrorInfo(code="overloaded", message=f"instance {self.service.instance_id} shut down")
        self.fail(pq, error, queue_ms=_ms(waited))
        self._answer_followers(key, None, error)

    def _answer_followers(self, key: PlanKey | None, entry: CachedPlan | None, error: ErrorInfo | None) -> None:
        if key is None:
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
        backend = endpoint.backend
        telemetry.publish(lambda: request_record(pq, outcome, backend.id, backend.version, service.instance_id))
        return True
