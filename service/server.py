"""The planning service: one Zenoh session, queryables per served plant, a liveliness token per
plant, the worker pool, the fleet-wide cache and telemetry.

Key expressions for each plant ``<p>`` (see docs/service.md):
``corridor/<p>/plan``, ``/stations``, ``/plant``, ``/health``, ``/telemetry`` (queryables),
``corridor/<p>/telemetry/requests`` (one RequestRecord per plan request, MessagePack) and the
liveliness token ``corridor/<p>/service/<instance>``.

Threads: Zenoh calls the queryable callbacks; they decode, answer cache hits and errors at
once, and hand misses to the WorkerPool. Planning never runs on a Zenoh thread.
"""

from __future__ import annotations

import logging
import os
import secrets
import socket
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import msgspec

from corridor.schemas.wire import (
    CacheStats,
    ErrorInfo,
    HealthReply,
    PlanReply,
    PlanRequest,
    PlantSummary,
    RequestRecord,
    StationsReply,
    Timing,
)

from .cache import CachedPlan, LegCache, PlanCache, PlanKey, SingleFlight, warm_up
from .codec import (
    Format,
    ServiceError,
    check_request,
    decode_plan_request,
    detect_format,
    encode,
    obstacles_key,
    request_from_parameters,
    target_key,
    target_text,
    zenoh_encoding,
)
from .plant_backend import PlantBackend, load_backends
from .settings import ServiceSettings, zenoh_config
from .telemetry import Telemetry
from .workers import Job, WorkerPool

log = logging.getLogger("corridor.service")

QUERYABLES = ("plan", "stations", "plant", "health", "telemetry")
#: Seconds a draining instance still plans queries routed to it before routers saw its hand-over.
HANDOVER_S = 0.2
RECORDS_SUFFIX = "telemetry/requests"


def key_expressions(plant: str, instance: str = "<instance>") -> dict[str, str]:
    """Every key expression the service uses for ``plant``."""
    keys = {name: f"corridor/{plant}/{name}" for name in QUERYABLES}
    keys["records"] = f"corridor/{plant}/{RECORDS_SUFFIX}"
    keys["liveliness"] = f"corridor/{plant}/service/{instance}"
    return keys


def default_instance_id() -> str:
    """``<host>-<pid>-<random>`` with characters safe in a key expression."""
    host = "".join(c if c.isalnum() or c in "-_." else "-" for c in socket.gethostname()) or "host"
    return f"{host}-{os.getpid()}-{secrets.token_hex(2)}"


def _ms(seconds: float) -> float:
    return seconds * 1000.0


@dataclass
class _Context:
    """One plan query on its way through the service."""

    query: Any
    fmt: Format
    arrived: float
    received_at: float
    decode_ms: float = 0.0
    request: PlanRequest | None = None
    vehicle: str = ""
    deadline: float = 0.0
    done: bool = False
    lock: threading.Lock = field(default_factory=threading.Lock)


class PlantEndpoint:
    """The queryables, publisher and liveliness token of one plant on one instance."""

    def __init__(self, service: PlanService, backend: PlantBackend) -> None:
        self.service = service
        self.backend = backend
        self.settings = service.settings
        self.keys = key_expressions(backend.id, service.instance_id)
        self.leg_cache = LegCache(self.settings.leg_cache_max_entries, self.settings.leg_cache_max_bytes)
        self.telemetry: Telemetry | None = None
        self._static: dict[tuple[str, Format], bytes] = {}
        self._reply_keys: dict[str, Any] = {}
        self._encodings: dict[str, Any] = {}
        self._declared: dict[str, Any] = {}
        self._publisher: Any = None
        self._token: Any = None

    # -- declarations ------------------------------------------------------------------------
    def declare(self, session: Any) -> None:
        """Declare the queryables, the records publisher and the liveliness token."""
        import zenoh

        # parsed once: every reply reuses them
        self._reply_keys = {name: zenoh.KeyExpr(self.keys[name]) for name in QUERYABLES}
        self._encodings = {fmt: zenoh.Encoding(zenoh_encoding(fmt)) for fmt in ("msgpack", "json")}
        publish = None
        if self.settings.publish_records:
            self._publisher = session.declare_publisher(
                self.keys["records"], encoding=zenoh.Encoding("application/msgpack")
            )
            publish = self._publisher.put
        self.telemetry = Telemetry(self.backend.id, self.service.instance_id, publish)
        handlers: dict[str, Callable[[Any], None]] = {
            "plan": self._on_plan,
            "stations": self._on_static("stations"),
            "plant": self._on_static("plant"),
            "health": self._on_health,
            "telemetry": self._on_telemetry,
        }
        for name, handler in handlers.items():
            self._declared[name] = session.declare_queryable(self.keys[name], _callback(handler), complete=True)
        self._token = session.liveliness().declare_token(self.keys["liveliness"])

    def hand_over_plan(self, session: Any) -> None:
        """Shutdown: make routers send new plan queries to the other instances.

        A zenoh 1.x router does not drop its cached query routes when one of two ``complete``
        queryables on a key is undeclared (the merged queryable info is unchanged), so it kept
        sending every plan query here; any queryable *declaration* on the key drops them, and
        BEST_MATCHING prefers a complete queryable. So: an incomplete stand-in (same handler)
        is declared, the complete one undeclared, and a second stand-in declared (routes dropped
        again, now without this instance's complete queryable) before the first goes. Queries
        routed here meanwhile still reach a handler; later ones reach this instance only when
        no other serves the plant (answered ``overloaded``). See docs/service.md, *Drain and failover*."""
        complete = self._declared.pop("plan", None)
        if complete is None:
            return
        handler = _callback(self._on_plan)
        first = session.declare_queryable(self.keys["plan"], handler, complete=False)
        complete.undeclare()
        self._declared["plan"] = session.declare_queryable(self.keys["plan"], handler, complete=False)
        first.undeclare()

    def close(self) -> None:
        """Undeclare the token, stop the telemetry publisher. The queryables stay declared until
        the session closes: closing the session removes them from the routers' routes, undeclaring
        them one by one would leave stale routes to this instance (see ``hand_over_plan``)."""
        if self._token is not None:
            self._token.undeclare()
            self._token = None
        if self.telemetry is not None:
            self.telemetry.close()
        if self._publisher is not None:
            self._publisher.undeclare()
            self._publisher = None

    # -- plan --------------------------------------------------------------------------------
    def _on_plan(self, query: Any) -> None:
        arrived = time.perf_counter()
        telemetry = self.telemetry
        assert telemetry is not None
        telemetry.begin()
        payload = query.payload.to_bytes() if query.payload is not None else None
        encoding = str(query.encoding) if query.encoding is not None else None
        parameters = "" if payload else str(query.parameters)
        ctx = _Context(query, detect_format(payload, encoding, parameters), arrived, time.time())
        try:
            self._accept(ctx, payload, parameters)
        except ServiceError as exc:
            self._reply_error(ctx, exc.info())
        except Exception as exc:  # noqa: BLE001 - the service never dies on a request
            log.exception("internal error on a plan query")
            self._reply_error(ctx, ErrorInfo(code="internal", message=f"{type(exc).__name__}: {exc}"))

    def _accept(self, ctx: _Context, payload: bytes | None, parameters: str) -> None:
        settings = self.settings
        if payload is not None and len(payload) > settings.max_payload_bytes:
            raise ServiceError(
                "bad_request",
                "payload",
                f"payload of {len(payload)} bytes is over the limit max_payload_bytes={settings.max_payload_bytes}",
            )
        request = decode_plan_request(payload, ctx.fmt) if payload else request_from_parameters(parameters)
        ctx.request = request
        check_request(
            request,
            max_obstacles=settings.max_obstacles,
            max_polygon_points=settings.max_polygon_points,
            max_timeout=settings.max_timeout,
        )
        ctx.vehicle = self.backend.vehicle_name(request.vehicle)
        self.backend.check_stations(request)
        timeout = request.timeout if request.timeout is not None else settings.default_timeout
        ctx.deadline = ctx.arrived + timeout
        ctx.decode_ms = _ms(time.perf_counter() - ctx.arrived)
        if self.service.state == "starting" or not self.service.pool.accepting:
            raise ServiceError("overloaded", None, f"instance {self.service.instance_id} is {self.service.state}")
        use_cache = request.use_cache and settings.cache_max_entries > 0
        key = None
        if use_cache:
            key = PlanKey(
                self.backend.id,
                self.backend.version,
                ctx.vehicle,
                request.algorithm,
                target_key(request.start),
                target_key(request.goal),
                obstacles_key(request.obstacles),
            )
            entry = self.service.cache.get(key)
            if entry is not None:
                self._reply_plan(ctx, entry, cache="hit")
                return
            if self.service.flights.join(key, ctx):
                return
        job = Job(
            run=lambda waited: self._plan_job(ctx, key, waited),
            expire=lambda waited: self._expire_job(ctx, key, waited),
            deadline=ctx.deadline,
            enqueued_at=time.perf_counter(),
        )
        if not self.service.pool.submit(job):
            error = ServiceError(
                "overloaded",
                None,
                f"{self.service.pool.depth} plan requests already wait (queue_size={settings.queue_size}); "
                "retry later or ask another instance",
            ).info()
            self._reply_error(ctx, error)
            self._answer_followers(key, None, error)

    def _plan_job(self, ctx: _Context, key: PlanKey | None, waited: float) -> None:
        started = time.perf_counter()
        assert ctx.request is not None
        try:
            reply = self.backend.plan(ctx.request, ctx.deadline, self.leg_cache)
        except Exception as exc:  # noqa: BLE001
            log.exception("internal error while planning")
            reply = self.backend.error_reply(
                ErrorInfo(code="internal", message=f"{type(exc).__name__}: {exc}"), ctx.request.algorithm
            )
        plan_ms = _ms(time.perf_counter() - started)
        if reply.status == "ok" and len(reply.path) > self.settings.max_poses_per_reply:
            reply = self.backend.error_reply(
                ErrorInfo(
                    code="bad_request",
                    field="path",
                    message=f"the path has {len(reply.path)} poses, over the limit "
                    f"max_poses_per_reply={self.settings.max_poses_per_reply}",
                ),
                ctx.request.algorithm,
            )
        if reply.status != "ok":
            assert reply.error is not None
            self._reply_error(ctx, reply.error, reply=reply, queue_ms=_ms(waited), plan_ms=plan_ms)
            self._answer_followers(key, None, reply.error)
            return
        entry = self.service.cache.put(key, reply) if key is not None else None
        if entry is None:
            entry = CachedPlan(reply, 0)
        self._reply_plan(ctx, entry, cache="miss" if key is not None else "off", queue_ms=_ms(waited), plan_ms=plan_ms)
        self._answer_followers(key, entry, None)

    def _expire_job(self, ctx: _Context, key: PlanKey | None, waited: float) -> None:
        if self.service.state == "serving":
            error = ErrorInfo(
                code="timeout",
                field="timeout",
                message=f"the request's deadline passed after {waited:.3f} s waiting for a worker",
            )
        else:
            error = ErrorInfo(code="overloaded", message=f"instance {self.service.instance_id} shut down")
        self._reply_error(ctx, error, queue_ms=_ms(waited))
        self._answer_followers(key, None, error)

    def _answer_followers(self, key: PlanKey | None, entry: CachedPlan | None, error: ErrorInfo | None) -> None:
        if key is None:
            return
        for follower in self.service.flights.finish(key):
            if entry is not None:
                self._reply_plan(follower, entry, cache="shared")
            else:
                assert error is not None
                self._reply_error(follower, error)

    # -- replying ----------------------------------------------------------------------------
    def _reply_plan(
        self, ctx: _Context, entry: CachedPlan, *, cache: str, queue_ms: float = 0.0, plan_ms: float = 0.0
    ) -> None:
        computed = cache in ("miss", "off")
        source = entry.reply.timing
        timing = Timing(
            queue_ms=queue_ms,
            decode_ms=ctx.decode_ms,
            phases=dict(source.phases) if computed else {},
            legs=list(source.legs) if computed else [],
        )
        request = ctx.request
        assert request is not None
        t0 = time.perf_counter()
        entry.raw_parts(ctx.fmt)  # the path's encoding: done once per cached plan and format
        shell = entry.reply_for(
            ctx.fmt,
            cache_hit=not computed,
            shared=cache == "shared",
            request_id=request.request_id,
            instance=self.service.instance_id,
            timing=timing,
        )
        t1 = time.perf_counter()
        # the reply cannot hold its own encoding time: it reports the path's (and the shell's
        # previous) encoding; the telemetry record gets the exact figure
        timing.encode_ms = _ms(t1 - t0) + entry.shell_ms
        timing.total_ms = _ms(t1 - ctx.arrived)
        data = encode(shell, ctx.fmt)
        t2 = time.perf_counter()
        entry.shell_ms = _ms(t2 - t1)
        exact = Timing(queue_ms=queue_ms, decode_ms=ctx.decode_ms, encode_ms=_ms(t2 - t0), phases=timing.phases)
        exact.legs = timing.legs
        self._send(
            ctx,
            data,
            "ok",
            cache,
            queue_ms,
            plan_ms,
            None,
            lambda: self._record(ctx, "ok", cache, exact, plan_ms, len(entry.reply.path), None, t2),
        )

    def _reply_error(
        self,
        ctx: _Context,
        error: ErrorInfo,
        *,
        reply: PlanReply | None = None,
        queue_ms: float = 0.0,
        plan_ms: float = 0.0,
    ) -> None:
        request = ctx.request
        algorithm = request.algorithm if request is not None else ""
        base = reply if reply is not None else self.backend.error_reply(error, algorithm)
        timing = Timing(
            queue_ms=queue_ms,
            decode_ms=ctx.decode_ms,
            phases=dict(base.timing.phases),
            legs=list(base.timing.legs),
        )
        out = msgspec.structs.replace(
            base,
            error=error,
            request_id=request.request_id if request is not None else None,
            instance=self.service.instance_id,
            timing=timing,
        )
        t0 = time.perf_counter()
        timing.total_ms = _ms(t0 - ctx.arrived)
        data = encode(out, ctx.fmt)
        t1 = time.perf_counter()
        timing.encode_ms = _ms(t1 - t0)
        self._send(
            ctx,
            data,
            "error",
            "miss",
            queue_ms,
            plan_ms,
            error.code,
            lambda: self._record(ctx, "error", "miss", timing, plan_ms, 0, error.code, t1),
        )

    def _send(
        self,
        ctx: _Context,
        data: bytes,
        status: str,
        cache: str,
        queue_ms: float,
        plan_ms: float,
        error_code: str | None,
        record: Callable[[], RequestRecord],
    ) -> bool:
        """Reply once (counted in telemetry first), finalise the query, queue the record (built
        on the telemetry thread); False if the query was answered already."""
        with ctx.lock:
            if ctx.done:
                return False
            ctx.done = True
        telemetry = self.telemetry
        assert telemetry is not None
        algorithm = ctx.request.algorithm if ctx.request is not None else ""
        telemetry.account(
            algorithm, status, cache, _ms(time.perf_counter() - ctx.arrived), queue_ms, plan_ms, error_code
        )
        try:
            ctx.query.reply(self._reply_keys["plan"], data, encoding=self._encodings[ctx.fmt])
        except Exception:  # noqa: BLE001 - the querier may be gone; still account for the reply
            log.debug("reply failed (querier gone?)", exc_info=True)
        finally:
            try:
                ctx.query.drop()
            except Exception:  # noqa: BLE001
                log.debug("query drop failed", exc_info=True)
        telemetry.publish(record)
        return True

    def _record(
        self,
        ctx: _Context,
        status: str,
        cache: str,
        timing: Timing,
        plan_ms: float,
        poses: int,
        error_code: str | None,
        replied: float,
    ) -> RequestRecord:
        """The RequestRecord of a finished request (``replied`` = perf_counter when its reply was
        encoded); built on the telemetry thread."""
        request = ctx.request
        total_ms = _ms(replied - ctx.arrived)
        return RequestRecord(
            plant=self.backend.id,
            algorithm=request.algorithm if request is not None else "",
            status=status,  # type: ignore[arg-type]
            cache=cache,  # type: ignore[arg-type]
            total_ms=total_ms,
            plant_version=self.backend.version,
            instance=self.service.instance_id,
            request_id=request.request_id if request is not None else None,
            vehicle=ctx.vehicle,
            start=target_text(request.start) if request is not None else "",
            goal=target_text(request.goal) if request is not None else "",
            error_code=error_code,
            queue_ms=timing.queue_ms,
            decode_ms=timing.decode_ms,
            encode_ms=timing.encode_ms,
            plan_ms=plan_ms,
            phases=timing.phases,
            legs=timing.legs,
            poses=poses,
            format=ctx.fmt,
            received_at=ctx.received_at,
        )

    # -- the other queryables ----------------------------------------------------------------
    def _query_format(self, query: Any) -> Format:
        payload = query.payload.to_bytes() if query.payload is not None else None
        encoding = str(query.encoding) if query.encoding is not None else None
        return detect_format(payload, encoding, str(query.parameters))

    def _reply_simple(self, query: Any, name: str, message: Any, fmt: Format) -> None:
        try:
            query.reply(self._reply_keys[name], encode(message, fmt), encoding=self._encodings[fmt])
        except Exception:  # noqa: BLE001
            log.debug("reply failed (querier gone?)", exc_info=True)
        finally:
            query.drop()

    def _on_static(self, name: str) -> Callable[[Any], None]:
        def handler(query: Any) -> None:
            assert self.telemetry is not None
            self.telemetry.count_query(name)
            fmt = self._query_format(query)
            data = self._static.get((name, fmt))
            if data is None:
                message: StationsReply | PlantSummary
                try:
                    message = self.backend.stations_reply() if name == "stations" else self.backend.summary_reply()
                except Exception as exc:  # noqa: BLE001
                    log.exception("building the %s reply failed", name)
                    kind = StationsReply if name == "stations" else PlantSummary
                    message = kind(status="error", error=ErrorInfo(code="internal", message=str(exc)))
                message.instance = self.service.instance_id
                data = encode(message, fmt)
                if message.status == "ok":
                    self._static[(name, fmt)] = data
            try:
                query.reply(self._reply_keys[name], data, encoding=self._encodings[fmt])
            except Exception:  # noqa: BLE001
                log.debug("reply failed (querier gone?)", exc_info=True)
            finally:
                query.drop()

        return handler

    def health(self) -> HealthReply:
        """The current health of this plant on this instance."""
        service = self.service
        state = service.state
        return HealthReply(
            status="ok",
            healthy=state == "serving",
            state=state,  # type: ignore[arg-type]
            plant=self.backend.id,
            plant_version=self.backend.version,
            instance=service.instance_id,
            uptime_s=time.monotonic() - service.started_monotonic,
            workers=service.pool.workers,
            queue_depth=service.pool.depth,
            queue_capacity=service.pool.queue_size,
            in_flight=self.telemetry.in_flight() if self.telemetry else 0,
            prepared=self.backend.prepared,
        )

    def _on_health(self, query: Any) -> None:
        assert self.telemetry is not None
        self.telemetry.count_query("health")
        self._reply_simple(query, "health", self.health(), self._query_format(query))

    def cache_stats(self) -> CacheStats:
        """The fleet-wide plan cache and this plant's leg cache."""
        plans, legs = self.service.cache.lru, self.leg_cache.lru
        return CacheStats(
            entries=len(plans),
            bytes=plans.bytes,
            max_entries=plans.max_entries,
            max_bytes=plans.max_bytes,
            hits=plans.hits,
            misses=plans.misses,
            evictions=plans.evictions,
            invalidations=plans.invalidations,
            leg_entries=len(legs),
            leg_bytes=legs.bytes,
            leg_hits=legs.hits,
            leg_misses=legs.misses,
        )

    def _on_telemetry(self, query: Any) -> None:
        assert self.telemetry is not None
        self.telemetry.count_query("telemetry")
        summary = self.telemetry.summary(self.backend.version, self.cache_stats())
        self._reply_simple(query, "telemetry", summary, self._query_format(query))

    # -- reload ------------------------------------------------------------------------------
    def replace_backend(self, backend: PlantBackend) -> bool:
        """Swap in a reloaded plant; a new version drops this plant's cached plans and legs
        (other plants keep theirs). Returns True when the version changed."""
        old = self.backend
        self.backend = backend
        if backend.version == old.version:
            return False
        self._static.clear()
        self.leg_cache = LegCache(self.settings.leg_cache_max_entries, self.settings.leg_cache_max_bytes)
        dropped = self.service.cache.invalidate_plant(backend.id, keep_version=backend.version)
        log.info(
            "plant %s: version %s -> %s, %d cached plans dropped",
            backend.id,
            old.version,
            backend.version,
            dropped,
        )
        return True


def _callback(handler: Callable[[Any], None]) -> Any:
    """Run ``handler`` directly on the Zenoh thread (it is short; planning goes to the pool)."""
    import zenoh

    return zenoh.handlers.Callback(handler, indirect=False)


class PlanService:
    """A running planning service: ``PlanService(settings).start()`` ... ``close()``."""

    def __init__(self, settings: ServiceSettings, backends: list[PlantBackend] | None = None) -> None:
        self.settings = settings
        self.instance_id = settings.instance_id or default_instance_id()
        self.state = "starting"
        self.started_monotonic = time.monotonic()
        self.cache = PlanCache(settings.cache_max_entries, settings.cache_max_bytes)
        self.flights = SingleFlight()
        self.pool = WorkerPool(settings.worker_count(), settings.queue_size)
        self._backends = backends
        self.endpoints: dict[str, PlantEndpoint] = {}
        self.session: Any = None
        self.startup_s = 0.0
        self._closed = threading.Event()
        self._preparer: threading.Thread | None = None

    def start(self) -> PlanService:
        """Load and prepare the plants (unless given), open the session, declare, warm up."""
        began = time.perf_counter()
        import zenoh

        config = zenoh_config(self.settings)  # a bad Zenoh configuration fails before any loading
        backends = self._backends if self._backends is not None else load_backends(self.settings.plants)
        seen: set[str] = set()
        for backend in backends:
            if backend.id in seen:
                raise ServiceError("bad_request", "plants", f"plant id {backend.id!r} is served twice")
            seen.add(backend.id)
        self.session = zenoh.open(config)
        try:
            for backend in backends:
                endpoint = PlantEndpoint(self, backend)
                self.endpoints[backend.id] = endpoint
            if self.settings.warm_kernels:
                for endpoint in self.endpoints.values():
                    seconds = endpoint.backend.warm_kernels()
                    log.info("plant %s: numba kernels warm in %.2f s", endpoint.backend.id, seconds)
            if self.settings.prepare == "before_ready" or self.settings.warm_up:
                for endpoint in self.endpoints.values():
                    self._prepare(endpoint.backend, self.pool.workers)
            if self.settings.warm_up:
                for endpoint in self.endpoints.values():
                    self.warm_up(endpoint)
            for endpoint in self.endpoints.values():
                endpoint.declare(self.session)
        except BaseException:
            self.close()
            raise
        self.state = "serving"
        self.startup_s = time.perf_counter() - began
        pending = [e.backend for e in self.endpoints.values() if not e.backend.prepared]
        if self.settings.prepare == "background" and pending:
            self._preparer = threading.Thread(
                target=lambda: [self._prepare(b, 1) for b in pending], name="prepare", daemon=True
            )
            self._preparer.start()
        return self

    def _prepare(self, backend: PlantBackend, threads: int) -> None:
        seconds = backend.prepare(threads, stop=self._closed)
        if backend.prepared:
            log.info("plant %s prepared (heuristic fields) in %.2f s on %d thread(s)", backend.id, seconds, threads)

    def warm_up(self, endpoint: PlantEndpoint) -> tuple[int, int]:
        """Plan every ordered station pair of ``endpoint``'s plant into the caches."""
        backend = endpoint.backend
        ids = backend.station_ids()
        pairs = [(a, b) for a in ids for b in ids if a != b]

        def plan_one(start: Any, goal: Any) -> PlanReply:
            request = PlanRequest(start=start, goal=goal)
            deadline = time.perf_counter() + self.settings.max_timeout
            reply = backend.plan(request, deadline, endpoint.leg_cache)
            key = PlanKey(
                backend.id,
                backend.version,
                backend.vehicle_name(None),
                request.algorithm,
                target_key(request.start),
                target_key(request.goal),
                (),
            )
            self.cache.put(key, reply)
            return reply

        ok, failed = warm_up(
            pairs, plan_one, total=len(pairs), workers=self.pool.workers, label=f"warm-up {backend.id}"
        )
        log.info("warm-up of %s: %d station pairs cached, %d failed", backend.id, ok, failed)
        return ok, failed

    def ready_line(self) -> str:
        """The one log line that says the service is up, with every key expression."""
        parts = [f"ready in {self.startup_s:.2f} s: instance {self.instance_id}"]
        for plant, endpoint in self.endpoints.items():
            keys = endpoint.keys
            parts.append(
                f"plant {plant} (version {endpoint.backend.version}): "
                + " ".join(keys[name] for name in QUERYABLES)
                + f" records {keys['records']} liveliness {keys['liveliness']}"
            )
        parts.append(f"workers {self.pool.workers}, queue {self.pool.queue_size}, prepare {self.settings.prepare}")
        return "; ".join(parts)

    def reload(self, plant_id: str | None = None) -> list[str]:
        """Reload plant files from disk; returns the ids whose version changed."""
        changed = []
        for endpoint in list(self.endpoints.values()):
            if plant_id is not None and endpoint.backend.id != plant_id:
                continue
            backend = endpoint.backend.reloaded()
            if backend is not endpoint.backend and backend.version != endpoint.backend.version:
                self._prepare(backend, 1)
            if endpoint.replace_backend(backend):
                changed.append(backend.id)
        return changed

    def close(self) -> None:
        """Drain: hand plan queries over to other instances, answer every accepted request
        (planned within ``drain_timeout``, else ``overloaded``), close the session, wait for
        the planning threads. Safe to call twice."""
        if self._closed.is_set():
            return
        self._closed.set()
        self.state = "draining"
        handover = 0.0
        if self.session is not None:
            for endpoint in self.endpoints.values():
                endpoint.hand_over_plan(self.session)
            # plan queries a router sent here before it saw the hand-over are still planned
            handover = min(HANDOVER_S, self.settings.drain_timeout)
            time.sleep(handover)
        expired = self.pool.close(self.settings.drain_timeout - handover)
        if expired:
            log.warning("%d plan requests were answered 'overloaded' (drain_timeout reached)", expired)
        self.state = "stopped"
        if self._preparer is not None:
            self._preparer.join(5.0)  # stops after the field being computed
        for endpoint in self.endpoints.values():
            endpoint.close()
        if self.session is not None:
            self.session.close()
            self.session = None
        # no worker may be left inside a plan (or a zenoh call) when the interpreter exits
        if not self.pool.join():
            log.warning("a planning thread is still running after its deadline")

    def __enter__(self) -> PlanService:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()
