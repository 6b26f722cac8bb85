"""The Zenoh face of one plant on one instance: the queryables ``corridor/<p>/plan``,
``/stations``, ``/plant``, ``/health``, ``/telemetry``, the records publisher
``corridor/<p>/telemetry/requests`` and the liveliness token ``corridor/<p>/service/<instance>``
(key expressions: ``corridor.schemas.keys``). Plan queries go to ``PlanAdmission``; the other
queryables are answered here, on the Zenoh thread.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from corridor.core.lru import LRUStats
from corridor.schemas.keys import QUERYABLES, encoding_of, key_expressions
from corridor.schemas.wire import (
    CacheStats,
    CacheUse,
    ErrorInfo,
    HealthReply,
    PlantSummary,
    ProfileCacheStats,
    StationsReply,
)

from .admission import PlanAdmission
from .cache import LegCache
from .codec import Format, detect_format, encode
from .fleet_link import FleetLink
from .fleet_state import FleetStateHolder
from .plant_backend import PlantBackend
from .telemetry import Telemetry

if TYPE_CHECKING:
    from .lifecycle import PlanService

log = logging.getLogger("corridor.service")

#: ``complete`` of each queryable's declaration; the one place it is set (failover behind a
#: router depends on it: see issue 14).
COMPLETE: dict[str, bool] = {name: True for name in QUERYABLES}


def _callback(handler: Callable[[Any], None]) -> Any:
    """Run ``handler`` directly on the Zenoh thread (it is short; planning goes to the pool)."""
    import zenoh

    return zenoh.handlers.Callback(handler, indirect=False)


def _cache_use(stats: LRUStats) -> CacheUse:
    return CacheUse(
        entries=stats.entries,
        bytes=stats.bytes,
        max_entries=stats.max_entries,
        max_bytes=stats.max_bytes,
        hits=stats.hits,
        misses=stats.misses,
        evictions=stats.evictions,
    )


def _asks_another_instance(query: Any, instance_id: str) -> bool:
    """True when the selector names an instance (``?instance=<id>``) other than this one."""
    try:
        wanted = query.parameters.get("instance")
    except Exception:  # noqa: BLE001 - unparsable parameters: not addressed to anyone in particular
        return False
    return wanted is not None and wanted != instance_id


def _query_format(query: Any) -> Format:
    payload = query.payload.to_bytes() if query.payload is not None else None
    encoding = str(query.encoding) if query.encoding is not None else None
    return detect_format(payload, encoding, str(query.parameters))


class PlantEndpoint:
    """The queryables, publisher and liveliness token of one plant on one instance, with the
    plant's backend, leg cache and telemetry (a reload swaps the backend and leg cache)."""

    def __init__(self, service: PlanService, backend: PlantBackend) -> None:
        self.service = service
        self.backend = backend
        self.settings = service.settings
        self.keys = key_expressions(backend.id, service.instance_id)
        self.leg_cache = new_leg_cache(service)
        self.telemetry: Telemetry | None = None
        self.admission = PlanAdmission(service, self)
        self.fleet = FleetStateHolder(backend.id)
        self.link = FleetLink(self)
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
        self._encodings = {fmt: zenoh.Encoding(encoding_of(fmt)) for fmt in ("msgpack", "json")}
        publish = None
        if self.settings.publish_records:
            records_encoding = zenoh.Encoding(encoding_of("msgpack"))
            self._publisher = session.declare_publisher(self.keys["records"], encoding=records_encoding)
            publish = self._publisher.put
        self.telemetry = Telemetry(self.backend.id, self.service.instance_id, publish)
        self.link.declare(session)  # the fleet state first: plans are served under it
        handlers: dict[str, Callable[[Any], None]] = {
            "plan": self.admission.on_plan,
            "stations": self._on_static("stations"),
            "plant": self._on_static("plant"),
            "health": self._on_health,
            "telemetry": self._on_telemetry,
        }
        for name, handler in handlers.items():
            if name != "plan":
                handler = self._for_this_instance(handler)
            self._declared[name] = session.declare_queryable(
                self.keys[name], _callback(handler), complete=COMPLETE[name]
            )
        # this instance's own plan key: clients choose an instance from the liveliness tokens
        self._reply_keys["plan_direct"] = zenoh.KeyExpr(self.keys["plan_direct"])
        self._declared["plan_direct"] = session.declare_queryable(
            self.keys["plan_direct"], _callback(self.admission.on_plan), complete=True
        )
        self._token = session.liveliness().declare_token(self.keys["liveliness"])

    def hand_over_plan(self, session: Any) -> None:
        """Shutdown: make routers send new plan queries to the other instances.

        A zenoh 1.x router does not drop its cached query routes when one of two ``complete``
        queryables on a key is undeclared (the merged queryable info is unchanged), so it kept
        sending every plan query here; any queryable *declaration* on the key drops them, and
        BEST_MATCHING prefers a complete queryable. So: an incomplete stand-in (same handler) is
        declared, the complete one undeclared, and a second stand-in declared (routes dropped
        again, now without this instance's complete queryable) before the first goes. Queries
        routed here meanwhile still reach a handler; later ones reach this instance only when no
        other serves the plant (answered ``overloaded``). See docs/service.md, *Drain and failover*."""
        if self._token is not None:  # clients stop choosing this instance (docs/service.md)
            self._token.undeclare()
            self._token = None
        complete = self._declared.pop("plan", None)
        if complete is None:
            return
        handler = _callback(self.admission.on_plan)
        first = session.declare_queryable(self.keys["plan"], handler, complete=False)
        complete.undeclare()
        self._declared["plan"] = session.declare_queryable(self.keys["plan"], handler, complete=False)
        first.undeclare()

    def close(self) -> None:
        """Undeclare the token, stop the telemetry publisher. The queryables stay declared until
        the session closes: closing the session removes them from the routers' routes; undeclaring
        them one by one would leave stale routes to this instance (see ``hand_over_plan``)."""
        if self._token is not None:
            self._token.undeclare()
            self._token = None
        self.link.close()
        if self.telemetry is not None:
            self.telemetry.close()
        if self._publisher is not None:
            self._publisher.undeclare()
            self._publisher = None

    # -- replying ----------------------------------------------------------------------------
    def reply_plan(self, query: Any, data: bytes, fmt: Format) -> None:
        """Send a plan reply on the key it was asked on (the plant's or this instance's own) and
        finalise the query (the querier may be gone: logged, not raised)."""
        direct = self._reply_keys.get("plan_direct")
        name = "plan_direct" if direct is not None and query.key_expr == direct else "plan"
        self._reply(query, name, data, fmt)

    def _reply(self, query: Any, name: str, data: bytes, fmt: Format) -> None:
        try:
            query.reply(self._reply_keys[name], data, encoding=self._encodings[fmt])
        except Exception:  # noqa: BLE001 - the querier may be gone
            log.debug("reply failed (querier gone?)", exc_info=True)
        finally:
            try:
                query.drop()
            except Exception:  # noqa: BLE001
                log.debug("query drop failed", exc_info=True)

    def encoding(self, fmt: Format) -> Any:
        """The Zenoh encoding of ``fmt`` replies."""
        return self._encodings[fmt]

    def clear_static(self) -> None:
        """Forget the encoded stations and plant replies (after a reload)."""
        self._static.clear()

    # -- the other queryables ----------------------------------------------------------------
    def _for_this_instance(self, handler: Callable[[Any], None]) -> Callable[[Any], None]:
        """``handler``, except that a query naming another instance (``?instance=<id>``) gets no
        reply from this one (the named instance answers it)."""
        instance_id = self.service.instance_id

        def addressed(query: Any) -> None:
            if _asks_another_instance(query, instance_id):
                query.drop()
                return
            handler(query)

        return addressed

    def _on_static(self, name: str) -> Callable[[Any], None]:
        def handler(query: Any) -> None:
            assert self.telemetry is not None
            self.telemetry.count_query(name)
            fmt = _query_format(query)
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
            self._reply(query, name, data, fmt)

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
        fmt = _query_format(query)
        self._reply(query, "health", encode(self.health(), fmt), fmt)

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
            leg_max_entries=legs.max_entries,
            leg_max_bytes=legs.max_bytes,
            leg_evictions=legs.evictions,
            profiles=[
                ProfileCacheStats(vehicle, **{name: _cache_use(stats) for name, stats in caches.items()})
                for vehicle, caches in self.backend.plant.cache_stats().items()
            ],
        )

    def _on_telemetry(self, query: Any) -> None:
        assert self.telemetry is not None
        self.telemetry.count_query("telemetry")
        summary = self.telemetry.summary(self.backend.version, self.cache_stats())
        fmt = _query_format(query)
        self._reply(query, "telemetry", encode(summary, fmt), fmt)


def new_leg_cache(service: PlanService) -> LegCache:
    """An empty leg cache sized by the settings (one per plant version)."""
    settings = service.settings
    return LegCache(settings.leg_cache_max_entries, settings.leg_cache_max_bytes)
