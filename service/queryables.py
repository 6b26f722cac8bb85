"""The Zenoh face of one plant on one instance: the queryables ``corridor/<p>/plan``,
``/stations``, ``/plant``, ``/health``, ``/telemetry``, the records publisher
``corridor/<p>/telemetry/requests`` and the liveliness token ``corridor/<p>/service/<instance>``
(key expressions: ``corridor.schemas.keys``). Plan queries go to ``PlanAdmission``; the other
queryables are answered here, on the Zenoh thread. The endpoint hands its parts their
collaborators (the ``Instance``, its ``ServedPlant``, fleet state, reply sender), not itself.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from typing import Any

import msgspec

from corridor.core.lru import LRUCache, LRUStats
from corridor.schemas.keys import QUERYABLES, encoding_of, key_expressions, liveliness_key
from corridor.schemas.wire import CacheStats, CacheUse, HealthReply, ProfileCacheStats

from .admission import PlanAdmission
from .cache import LegCache, new_leg_cache
from .codec import Format, detect_format, encode
from .fleet_link import FleetLink
from .fleet_state import FleetStateHolder
from .instance import Instance, ServedPlant
from .plan_shares import SHARES_PROBE, SHARES_PROBE_NAME, PlanShares, query_digest
from .plant_backend import PlantBackend
from .replies import static_reply
from .telemetry import Telemetry
from .traffic.keys import TrafficKeys
from .traffic.reserved import TrafficDesk

log = logging.getLogger("corridor.service")

#: ``complete`` of each queryable's declaration; the one place it is set (failover behind a
#: router depends on it: see issue 14). The shared plan key is incomplete: Zenoh's default
#: ``BEST_MATCHING`` then sends a plain get to every instance, and ``PlanShares`` picks the one
#: that answers it (docs/fleet.md).
COMPLETE: dict[str, bool] = {name: name != "plan" for name in QUERYABLES}


def _callback(handler: Callable[[Any], None]) -> Any:
    """Run ``handler`` directly on the Zenoh thread (it is short; planning goes to the pool)."""
    import zenoh

    return zenoh.handlers.Callback(handler, indirect=False)


#: The counters and limits of an LRU that the cache statistics report (``CacheUse``'s fields).
_LRU_FIELDS = ("bytes", "max_entries", "max_bytes", "hits", "misses", "evictions")


def _cache_use(stats: LRUStats) -> CacheUse:
    return CacheUse(entries=stats.entries, **{name: getattr(stats, name) for name in _LRU_FIELDS})


def _lru_fields(lru: LRUCache, prefix: str = "") -> dict[str, int]:
    """``_LRU_FIELDS`` of ``lru`` and its entries, each name after ``prefix``."""
    fields = {prefix + name: getattr(lru, name) for name in _LRU_FIELDS}
    fields[prefix + "entries"] = len(lru)
    return fields


def _asks_another_instance(query: Any, instance_id: str) -> bool:
    """True when the selector names an instance (``?instance=<id>``) other than this one."""
    try:
        wanted = query.parameters.get("instance")
    except Exception:  # noqa: BLE001 - unparsable parameters: not addressed to anyone in particular
        return False
    return wanted is not None and wanted != instance_id


class RoutedQuery:
    """A Zenoh query with the name of the queryable that received it (``reply_on``: ``plan`` or
    ``plan_direct``), so its reply goes on that queryable's key: a wildcard query such as
    ``corridor/<p>/instance/*/plan`` must be answered on the instance's own key."""

    __slots__ = ("_query", "reply_on")

    def __init__(self, query: Any, reply_on: str) -> None:
        self._query = query
        self.reply_on = reply_on

    def __getattr__(self, name: str) -> Any:
        return getattr(self._query, name)


def _query_format(query: Any) -> Format:
    payload = query.payload.to_bytes() if query.payload is not None else None
    encoding = str(query.encoding) if query.encoding is not None else None
    return detect_format(payload, encoding, str(query.parameters))


class PlantEndpoint:
    """The queryables, publisher and liveliness token of one plant on one instance, with the
    plant it serves (``plant``: backend and leg cache, swapped on reload) and its telemetry."""

    def __init__(self, instance: Instance, backend: PlantBackend) -> None:
        self.instance = instance
        self.settings = instance.settings
        self.keys = key_expressions(backend.id, instance.id)
        self.plant = ServedPlant(backend, new_leg_cache(instance.settings))
        self.telemetry: Telemetry | None = None
        self.fleet = FleetStateHolder(backend.id, instance.settings)
        self.link = FleetLink(instance, self.plant, self.fleet, self.keys)
        self.admission = PlanAdmission(instance, self.plant, self.fleet, self.reply_plan, self.link.publish_plan)
        self.traffic = TrafficDesk(backend.id, instance.settings)  # reserved plans (docs/traffic.md)
        self.traffic_keys = TrafficKeys(self.traffic, lambda: self.plant.backend, self.keys)
        self.admission.traffic = self.traffic
        self.traffic.granted = self.traffic_keys.remember
        self.shares = PlanShares(instance.id, instance.settings.share_grace_s)
        self._static: dict[tuple[str, Format], bytes] = {}
        self._reply_keys: dict[str, Any] = {}
        self._encodings: dict[str, Any] = {}
        self._declared: dict[str, Any] = {}
        self._publisher: Any = None
        self._token: Any = None

    @property
    def backend(self) -> PlantBackend:
        """The backend of the plant served now."""
        return self.plant.backend

    @property
    def leg_cache(self) -> LegCache:
        """The leg cache of the plant version served now."""
        return self.plant.leg_cache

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
        self.telemetry = self.admission.telemetry = Telemetry(self.backend.id, self.instance.id, publish)
        self.link.telemetry = self.telemetry
        self.link.declare(session)  # the fleet state first: plans are served under it
        # who else serves the shared key: tokens, each verified by a probe of the health key
        self.shares.watch(session, liveliness_key(self.backend.id, "*"), self._probe(session))
        handlers: dict[str, Callable[[Any], None]] = {
            "plan": self._on_shared_plan,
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
            self.keys["plan_direct"], _callback(self._on_direct_plan), complete=True
        )
        self.traffic_keys.declare(session)
        # the token last: when the others see it, this instance answers its share already
        self._token = session.liveliness().declare_token(self.keys["liveliness"])

    def _probe(self, session: Any) -> Callable[[float], set[str]]:
        """The instances answering the plant's health key now (a get to every queryable there,
        ``?probe=shares``: not counted in telemetry): what proves a token real."""
        import zenoh

        selector = f"{self.keys['health']}?{SHARES_PROBE}"
        every = {"target": zenoh.QueryTarget.ALL, "consolidation": zenoh.ConsolidationMode.NONE}

        def probe(timeout: float) -> set[str]:
            found = set()
            for reply in session.get(selector, timeout=timeout, **every):
                if reply.ok is None:
                    continue
                try:
                    found.add(msgspec.msgpack.decode(reply.ok.payload.to_bytes(), type=HealthReply).instance)
                except msgspec.DecodeError:
                    log.debug("plan shares: an undecodable health reply on %s", reply.ok.key_expr)
            return found

        return probe

    def hand_over_plan(self, handover_s: float) -> None:
        """Shutdown: undeclare the token (clients stop choosing this instance, the other
        instances take over this one's share of the shared key), and keep answering that share
        for ``handover_s`` seconds (queries sent before the others saw the token go). Afterwards
        the shared queries are left to the others (all of them when no other is live: answered
        ``overloaded``). See docs/service.md, *Drain and failover*."""
        if self._token is not None:  # clients stop choosing this instance (docs/service.md)
            self._token.undeclare()
            self._token = None
        self.shares.drain(handover_s)

    def close(self) -> None:
        """Undeclare the token, stop the telemetry publisher. The queryables stay declared until
        the session closes: closing the session removes them from the routers' routes; undeclaring
        them one by one would leave stale routes to this instance (see ``hand_over_plan``)."""
        if self._token is not None:
            self._token.undeclare()
            self._token = None
        self.shares.close()
        self.link.close()
        self.traffic_keys.close()
        if self.telemetry is not None:
            self.telemetry.close()
        if self._publisher is not None:
            self._publisher.undeclare()
            self._publisher = None

    # -- replying ----------------------------------------------------------------------------
    def reply_plan(self, query: Any, data: bytes, fmt: Format) -> None:
        """Send a plan reply on the key of the queryable that received the query (the plant's or
        this instance's own: ``RoutedQuery.reply_on``) and finalise the query (the querier may be
        gone: logged, not raised)."""
        self._reply(query, getattr(query, "reply_on", "plan"), data, fmt)

    def _on_shared_plan(self, query: Any) -> None:
        """A query on the shared key: admitted when this instance owns it, else dropped at once."""
        try:
            zbytes = query.payload
            payload = zbytes.to_bytes() if zbytes is not None else None
            mine = self.shares.answers(query_digest(payload, "" if payload else str(query.parameters)))
        except Exception:  # noqa: BLE001 - when in doubt, answer (a duplicate, never a loss)
            log.debug("plan share decision failed", exc_info=True)
            mine = True
        if not mine:
            try:
                query.drop()
            except Exception:  # noqa: BLE001
                log.debug("query drop failed", exc_info=True)
            return
        self.admission.on_plan(RoutedQuery(query, "plan"))

    def _on_direct_plan(self, query: Any) -> None:
        """A query on this instance's own key (or a wildcard over the instance keys)."""
        self.admission.on_plan(RoutedQuery(query, "plan_direct"))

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

    def clear_static(self) -> None:
        """Forget the encoded stations and plant replies (after a reload)."""
        self._static.clear()

    # -- the other queryables ----------------------------------------------------------------
    def _for_this_instance(self, handler: Callable[[Any], None]) -> Callable[[Any], None]:
        """``handler``, except that a query naming another instance (``?instance=<id>``) gets no
        reply from this one (the named instance answers it)."""
        instance_id = self.instance.id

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
                backend = self.backend
                message = static_reply(name, backend.plant, backend.source)
                message.instance = self.instance.id
                data = encode(message, fmt)
                if message.status == "ok":
                    self._static[(name, fmt)] = data
            self._reply(query, name, data, fmt)

        return handler

    def health(self) -> HealthReply:
        """The current health of this plant on this instance."""
        instance = self.instance
        state = instance.state
        return HealthReply(
            status="ok",
            healthy=state == "serving",
            state=state,  # type: ignore[arg-type]
            plant=self.backend.id,
            plant_version=self.backend.version,
            instance=instance.id,
            uptime_s=time.monotonic() - instance.started_monotonic,
            workers=instance.pool.workers,
            queue_depth=instance.pool.depth,
            queue_capacity=instance.pool.queue_size,
            in_flight=self.telemetry.in_flight() if self.telemetry else 0,
            prepared=self.backend.prepared,
            peers=[name for name in self.shares.members() if name != instance.id],
        )

    def _on_health(self, query: Any) -> None:
        assert self.telemetry is not None
        if SHARES_PROBE_NAME not in str(query.parameters):  # the instances' own probes are not counted
            self.telemetry.count_query("health")
        fmt = _query_format(query)
        self._reply(query, "health", encode(self.health(), fmt), fmt)

    def cache_stats(self) -> CacheStats:
        """The fleet-wide plan cache and this plant's leg cache."""
        plans, legs = self.instance.cache.lru, self.leg_cache.lru
        return CacheStats(
            invalidations=plans.invalidations,
            **_lru_fields(plans),
            **_lru_fields(legs, "leg_"),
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
