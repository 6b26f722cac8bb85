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

Collaborators (given, not reached through an owner): the ``Instance`` (id, settings, plan cache,
single-flight table, timer, pool, state), the ``ServedPlant`` (backend and leg cache, swapped on
reload), the plant's ``FleetStateHolder``, and the endpoint's ``send`` (a reply on the key it was
asked on), ``share`` (a computed plan to the other instances) and ``telemetry``.

Threads: ``on_plan`` runs on a Zenoh thread (short: it plans only a short plan that
``inline_plans`` lets run there); ``_run`` on a worker thread (or that Zenoh thread);
``_stop`` and ``_follower_deadline`` on the timer thread (or the closing thread).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import msgspec

from corridor.schemas.wire import ErrorInfo, PlanRequest, RequestRecord, Timing

from .cache import CachedPlan, PlanKey, plan_key
from .codec import Format, ServiceError, decode_plan_request, detect_format, request_from_parameters
from .hit_template import HitTemplate, hit_template
from .inline_plans import InlineGate
from .outcome import PlanOutcome, encode_outcome, request_record
from .plan_query import PlanQuery, columns_read
from .replies import error_reply, internal_error, plan_reply
from .route_memo import KnownPayload, RouteMemo, with_deadline
from .telemetry import Telemetry, phase_times
from .traffic.admitting import claim_and_encode, hit_job
from .traffic.reserved import TrafficDesk
from .vda_settings import chord_check, vda_settings
from .workers import Job, StopReason

if TYPE_CHECKING:
    from .fleet_state import FleetStateHolder
    from .instance import Instance, ServedPlant

log = logging.getLogger("corridor.service")


def _ms(seconds: float) -> float:
    return seconds * 1000.0


def _phase_times(outcome: PlanOutcome) -> dict[str, float]:
    """The per-phase times of an encoded outcome, for the telemetry histograms."""
    timing = outcome.timing
    if timing is None:
        return {}
    return phase_times(timing.decode_ms, timing.encode_ms, timing.phases)


def _worker_phases(
    pq: PlanQuery, started: float, waited: float, marks: dict[str, float], built: float
) -> dict[str, float]:
    """The service's phases of a planned request up to its reply (ms): ``admit`` (decoded to
    queued: cache lookup, single flight, submit), ``dispatch`` (the worker took it to planning:
    the fleet state), ``reply_build`` (the PlanReply of the RouteResult); the queue wait is
    ``queue_ms``, planning the planner's ``total``."""
    queued = started - waited
    phases = {"admit": max(_ms(queued - pq.arrived) - pq.decode_ms, 0.0)}
    if marks:
        phases["dispatch"] = _ms(marks["plan_start"] - started)
        phases["reply_build"] = _ms(built - marks["plan_end"])
    return phases


class PlanAdmission:
    """Admits and answers the plan queries of one plant endpoint."""

    def __init__(
        self,
        instance: Instance,
        plant: ServedPlant,
        fleet: FleetStateHolder,
        send: Callable[[Any, bytes, Format], None],
        share: Callable[[PlanKey, CachedPlan, int], None],
    ) -> None:
        self.instance = instance
        self.settings = instance.settings
        self.plant = plant
        self.fleet = fleet
        self.send = send
        self.share = share
        self.telemetry: Telemetry | None = None  # the endpoint's, set when the endpoint is declared
        self.routes = RouteMemo(instance.settings, plan_key)
        self.traffic: TrafficDesk | None = None  # the plant's reserved plans (set by the endpoint)
        self.inline = InlineGate()  # which short plans run on the Zenoh thread (inline_plans)

    # -- arrival -----------------------------------------------------------------------------
    def on_plan(self, query: Any) -> None:
        """The plan queryable's callback: never raises, every query gets one reply."""
        arrived = time.perf_counter()
        telemetry = self.telemetry
        assert telemetry is not None
        telemetry.begin()
        zbytes, zencoding = query.payload, query.encoding
        payload = zbytes.to_bytes() if zbytes is not None else None
        encoding = str(zencoding) if zencoding is not None else None
        if payload:
            known = self.routes.known(payload, encoding, self.plant.backend)
            if known is not None and self.instance.taking_plans:
                try:
                    self._known(query, known, arrived)  # a payload accepted before: no decoding, no checks
                    self.inline.ended()
                    return
                except Exception:  # noqa: BLE001 - nothing was sent: answered the ordinary way below
                    log.exception("the cache-hit fast path failed on a plan query")
        parameters = "" if payload else str(query.parameters)
        pq = PlanQuery(query, detect_format(payload, encoding, parameters), arrived, time.time())
        self._guarded(pq, self._accept, pq, payload, encoding, parameters)
        self.inline.ended()

    def _known(self, query: Any, known: KnownPayload, arrived: float) -> None:
        """A remembered payload: a hit answered from its pre-encoded reply when it has one for
        the cached entry, else as any request from the cache lookup on."""
        request = known.request
        decoded = time.perf_counter()
        entry = self.instance.cache.get(known.key) if self._caching(request) else None
        template = known.template
        if entry is not None and template is not None and template.entry is entry:
            self._template_hit(query, known, template, arrived, decoded)
            return
        pq = PlanQuery(query, known.fmt, arrived, time.time(), request=request, route=known.route, plan_key=known.key)
        pq.decode_ms = _ms(time.perf_counter() - arrived)
        if entry is not None:
            self._guarded(pq, self._hit, pq, entry)
            if known.fmt == "msgpack":
                try:
                    made = hit_template(entry, request, self.instance.id)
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
        telemetry = self.telemetry
        assert telemetry is not None
        request = known.request
        telemetry.account(request.algorithm, "ok", "hit", _ms(replied - arrived))
        self.send(query, data, "msgpack")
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
        backend = self.plant.backend
        template.record = request_record(pq, outcome, backend.id, backend.version, self.instance.id)
        return template.record

    def _guarded(self, pq: PlanQuery, step: Any, *args: Any) -> None:
        """Run ``step(*args)``; a ServiceError or any other exception is answered as an error."""
        try:
            step(*args)
        except ServiceError as exc:
            self.fail(pq, exc.info())
        except Exception as exc:  # noqa: BLE001 - the service never dies on a request
            log.exception("internal error on a plan query")
            self.fail(pq, internal_error(exc))

    def _accept(self, pq: PlanQuery, payload: bytes | None, encoding: str | None, parameters: str) -> None:
        settings = self.settings
        backend = self.plant.backend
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
        self._check_taking_plans()
        self._admit(pq)
        if payload:  # after admitting (a short plan is answered by now): off the reply's latency
            self.routes.remember(payload, encoding, pq.fmt, request, pq.route, pq.arrived, pq.plan_key)

    def _check_taking_plans(self) -> None:
        """ServiceError(overloaded) naming the state while the instance takes no plans."""
        instance = self.instance
        if not instance.taking_plans:
            raise ServiceError("overloaded", None, f"instance {instance.id} is {instance.state}")

    def _caching(self, request: PlanRequest) -> bool:
        """The request may be answered from (and fill) the plan cache."""
        return request.use_cache and self.settings.cache_max_entries > 0

    def _admit(self, pq: PlanQuery, looked_up: bool = False) -> None:
        """Answer from the cache (unless it was ``looked_up`` already and missed), follow an
        identical request in flight, or submit a job."""
        instance = self.instance
        request, route = pq.request, pq.route
        assert request is not None and route is not None
        key = None
        if self._caching(request):
            key = pq.plan_key if pq.plan_key is not None else plan_key(self.plant.backend, route)
            entry = None if looked_up else instance.cache.get(key)
            if entry is not None:
                self._hit(pq, entry)
                return
            if instance.flights.join(key, pq):
                instance.timer.schedule(pq.deadline, lambda: self._follower_deadline(pq))
                return
        job = Job(
            run=lambda waited: self._run(pq, key, waited),
            stop=lambda reason, waited, running: self._stop(pq, key, reason, waited, running),
            deadline=pq.deadline,
            client=pq.client,
        )
        # a reserved plan's schedule and grant (the reservation store) stay on a worker
        inline = not request.reserve and self.inline.allows(route, self.fleet, self.plant.backend, pq.arrived)
        if inline and instance.pool.run_inline(job):
            return  # answered on this thread: no hand-off to a worker for a plan this short
        refused = instance.pool.submit(job)
        if refused is not None:
            self.fail(pq, ErrorInfo(code="overloaded", message=f"{refused}; retry later or ask another instance"))
            self._readmit_followers(key)

    def _hit(self, pq: PlanQuery, entry: CachedPlan) -> None:
        """Answer a cache hit: here, or a reserved one (a schedule to compute) on a worker."""
        if self.traffic is None or pq.request is None or not pq.request.reserve:
            self.answer(pq, PlanOutcome.planned(entry, "hit"))
        elif (refused := self.instance.pool.submit(hit_job(pq, entry, self.answer, self._stop))) is not None:
            self.fail(pq, ErrorInfo(code="overloaded", message=f"{refused}; retry later or ask another instance"))

    def _readmit(self, pq: PlanQuery) -> None:
        """Admit a follower again whose leader ended without a plan for the leader's own reason."""
        if pq.answered:
            return
        if time.perf_counter() >= pq.deadline:
            self.fail(pq, self._timeout(time.perf_counter() - pq.arrived, "waiting for an identical request"))
            return
        try:
            self._check_taking_plans()
            self._admit(pq)
        except ServiceError as exc:
            self.fail(pq, exc.info())
        except Exception as exc:  # noqa: BLE001
            log.exception("internal error re-admitting a plan query")
            self.fail(pq, internal_error(exc))

    def _readmit_followers(self, key: PlanKey | None) -> None:
        if key is None:
            return
        for follower in sorted(self.instance.flights.finish(key), key=lambda f: f.deadline, reverse=True):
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
        backend = self.plant.backend
        route, request = pq.route, pq.request
        assert route is not None and request is not None
        # under the plant's fleet state: its blocked zones and obstacles added (fleet_state)
        planning = self.fleet.planning(route, self.plant.leg_cache if request.use_cache else None)
        marks: dict[str, float] = {}
        try:
            reply, poses = plan_reply(
                backend.plant,
                request.algorithm,
                lambda: backend.plan(planning.route, planning.legs),
                self.settings.max_poses_per_reply,
                marks,
                columns_read(request, key is not None),
            )
        except Exception as exc:  # noqa: BLE001
            log.exception("internal error while planning")
            reply, poses = error_reply(internal_error(exc), request.algorithm, backend.plant), None
        built = time.perf_counter()
        plan_ms = _ms(built - started)
        service = _worker_phases(pq, started, waited, marks, built)
        if reply.status != "ok" or poses is None:
            assert reply.error is not None
            outcome = PlanOutcome.failed(reply, _ms(waited), plan_ms)
            outcome.service, outcome.ready = service, time.perf_counter()
            self.answer(pq, outcome)
            self._answer_followers(key, None, reply.error)
            return
        # a plan computed while the fleet state changed is answered but not cached
        current = self.fleet.seq == planning.seq
        entry = self.instance.cache.put(key, reply, poses, planning.under) if key is not None and current else None
        shared = entry is not None
        if entry is None:
            entry = CachedPlan(reply, 0, poses)
        outcome = PlanOutcome.planned(entry, "miss" if key is not None else "off", _ms(waited), plan_ms)
        outcome.ready = time.perf_counter()
        service["cache_store"] = _ms(outcome.ready - built)
        outcome.service = service
        self.answer(pq, outcome)
        self._answer_followers(key, entry, None)
        if shared:
            assert key is not None
            self.share(key, entry, planning.seq)

    def _stop(self, pq: PlanQuery, key: PlanKey | None, reason: StopReason, waited: float, running: bool) -> None:
        """A job ends without its own result (workers.StopReason). A running job's worker goes on
        (its result may still fill the cache and serve the followers); a waiting one is gone."""
        instance_id = self.instance.id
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
            message = f"instance {instance_id} is shutting down; retry another instance"
        else:
            message = f"instance {instance_id} shut down before the plan finished; retry another instance"
        error = ErrorInfo(code="overloaded", message=message)
        self.fail(pq, error, queue_ms=_ms(waited))
        self._answer_followers(key, None, error)

    def _answer_followers(self, key: PlanKey | None, entry: CachedPlan | None, error: ErrorInfo | None) -> None:
        if key is None:
            return
        if error is not None and error.code == "timeout":
            self._readmit_followers(key)  # the leader's deadline is not theirs
            return
        for follower in self.instance.flights.finish(key):
            if entry is not None:
                self.answer(follower, PlanOutcome.planned(entry, "shared"))
            else:
                assert error is not None
                self.fail(follower, error)

    # -- answering ---------------------------------------------------------------------------
    def fail(self, pq: PlanQuery, error: ErrorInfo, *, queue_ms: float = 0.0) -> bool:
        """Answer ``pq`` with ``error`` (an error reply of this plant)."""
        reply = error_reply(error, pq.algorithm, self.plant.backend.plant)
        return self.answer(pq, PlanOutcome.failed(reply, queue_ms))

    def answer(self, pq: PlanQuery, outcome: PlanOutcome) -> bool:
        """Reply once (counted in telemetry first), finalise the query, queue its record (built on
        the telemetry thread); False if the query was answered already."""
        if pq.answered:
            return False
        instance = self.instance
        settings = self.settings
        vda = None
        if pq.request is not None and pq.request.vda5050 is not None and outcome.plan is not None:
            backend, request = self.plant.backend, pq.request
            vda = vda_settings(settings, instance.vda_headers, lambda v: chord_check(backend, v, request),
                               outcome.plan.reply.vehicle)
        done = claim_and_encode(self.traffic, self.fleet, self.plant.backend, pq, outcome,
                                lambda o: encode_outcome(pq, o, instance.id, vda))
        if done is None:
            return False  # answered already (a reserved query is claimed before its grant: no timeout after it)
        outcome, data = done
        telemetry = self.telemetry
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
        self.send(pq.query, data, pq.fmt)
        telemetry.add_phases(pq.algorithm, _phase_times(outcome))  # after the reply: off its latency
        backend = self.plant.backend
        telemetry.publish(lambda: request_record(pq, outcome, backend.id, backend.version, instance.id))
        return True
