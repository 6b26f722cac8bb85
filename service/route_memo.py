"""Checked routes of repeated plan requests: the cache-hit fast path's shortcut past
``adapter.route_request`` and the plan-cache key.

A fleet asks the same station pairs again and again. Checking such a request against the plant
(``route_request``: limits, vehicle and station ids, canonical targets, obstacles) and building
its plan-cache key cost more than the rest of a cache hit together, and give the same answer
every time for the same plant version. ``RouteMemo`` remembers that answer for requests that
hold station targets and no obstacles or VDA 5050 options, keyed by every field that
``route_request`` reads (the request id, poses and format do not change the route); the deadline
is the request's own. It also remembers the payloads of such requests byte for byte (with the
query's encoding): the same bytes again skip format detection and decoding too (``known``).
Both are bounded and forget everything when the plant is reloaded: the routes by count (their
stations and vehicle were checked, so an entry is small), the payloads by entries and by the bytes
each one really keeps (``known_bytes``: the payload, the decoded request id and the hit template),
and a payload over ``memo_max_payload_bytes`` is never remembered (a fleet's repeated request is
30-200 bytes; a big one gains nothing from skipping its decoding).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

from corridor.core.lru import LRUCache
from corridor.core.request import RouteRequest
from corridor.schemas.wire import PlanRequest, StationRef

from .adapter import route_request
from .cache import PlanKey
from .codec import Format
from .hit_template import HitTemplate

if TYPE_CHECKING:
    from .plant_backend import PlantBackend
    from .settings import ServiceSettings

#: Distinct checked routes remembered per plant endpoint (then it starts again empty).
MAX_ROUTES = 4096
#: What a remembered payload keeps besides its bytes, its request id and its template: the
#: KnownPayload, the decoded PlanRequest, its RouteRequest and PlanKey (shared with the route
#: memo), the LRU's key tuple and slot; measured about 700 bytes with CPython 3.12, rounded up.
KNOWN_OVERHEAD = 1024

_Memo = tuple[RouteRequest, PlanKey, float]


class KnownPayload:
    """A remembered payload: its format, decoded request, route (no deadline) and timeout, plan
    key, and the pre-encoded hit reply (``template``, set by the first hit that can have one)."""

    __slots__ = ("fmt", "request", "route", "timeout", "key", "template", "nbytes", "where")

    def __init__(
        self, fmt: Format, request: PlanRequest, route: RouteRequest, timeout: float, key: PlanKey
    ) -> None:
        self.fmt = fmt
        self.request = request
        self.route = route
        self.timeout = timeout
        self.key = key
        self.template: HitTemplate | None = None
        self.nbytes = 0  # what the memo counts for it (``known_bytes``), set by ``remember``
        self.where: tuple[bytes, str | None] = (b"", None)  # its memo key (payload, encoding)


def known_bytes(payload: bytes, request: PlanRequest, template: HitTemplate | None = None) -> int:
    """The bytes a remembered payload keeps: the payload, the decoded request id (a str of its
    own, beside the payload's copy), the hit template's reply bytes and KNOWN_OVERHEAD."""
    rid = request.request_id
    kept = len(payload) + (len(rid.encode()) if rid else 0) + KNOWN_OVERHEAD
    return kept + (len(template.data) if template is not None else 0)


def _station(target: object) -> int | str | None:
    """A hashable token of a station target, None for a pose."""
    if isinstance(target, int | str):
        return target
    if isinstance(target, StationRef):
        return target.id
    return None


def with_deadline(route: RouteRequest, deadline: float | None) -> RouteRequest:
    """``route`` with another deadline."""
    return RouteRequest(route.start, route.goal, route.algorithm, route.vehicle, route.obstacles, deadline)


def memo_key(request: PlanRequest) -> tuple | None:
    """The fields ``route_request`` reads, or None when the request is not remembered (a pose
    target, obstacles, VDA 5050 options, a timed plan: its reply is timed per request)."""
    if request.obstacles or request.vda5050 is not None or request.depart_at is not None or request.reserve:
        return None
    start, goal = _station(request.start), _station(request.goal)
    if start is None or goal is None:
        return None
    return (
        request.v,
        type(start),
        start,
        type(goal),
        goal,
        request.algorithm,
        request.vehicle,
        request.profile,
        request.timeout,
        request.spacing,
    )


class RouteMemo:
    """``route(request, arrived)`` -> ``(RouteRequest, PlanKey)`` of one plant backend, as
    ``route_request`` and ``key_of`` give them, remembered for requests ``memo_key`` accepts."""

    def __init__(
        self,
        settings: ServiceSettings,
        key_of: Callable[[PlantBackend, RouteRequest], PlanKey],
        max_routes: int = MAX_ROUTES,
    ) -> None:
        self.settings = settings
        self.key_of = key_of
        self.max_routes = max_routes
        self._backend: PlantBackend | None = None
        self._routes: dict[tuple, _Memo] = {}
        self._payloads = self._new_payloads()

    def __len__(self) -> int:
        return len(self._routes)

    def _new_payloads(self) -> LRUCache:
        return LRUCache(self.settings.memo_max_entries, self.settings.memo_max_bytes)

    @property
    def payloads(self) -> LRUCache:
        """The remembered payloads: an LRU by ``(payload, encoding)`` bounded by entries and bytes."""
        return self._payloads

    def _check_backend(self, backend: PlantBackend) -> None:
        if backend is not self._backend:
            self._routes = {}
            self._payloads = self._new_payloads()
            self._backend = backend

    def known(self, payload: bytes, encoding: str | None, backend: PlantBackend) -> KnownPayload | None:
        """What is known of a payload seen before with this encoding and remembered by
        ``remember``, else None. Its route has no deadline: ``with_deadline(route, arrived +
        timeout)`` is the route of a request that has to wait."""
        self._check_backend(backend)
        return self._payloads.get((payload, encoding))

    def remember(
        self,
        payload: bytes,
        encoding: str | None,
        fmt: Format,
        request: PlanRequest,
        route: RouteRequest,
        arrived: float,
        plan: PlanKey,
    ) -> None:
        """Remember an accepted payload (only one ``memo_key`` accepts: its route is the same for
        the same plant version)."""
        if memo_key(request) is None or route.deadline is None:
            return
        if len(payload) > self.settings.memo_max_payload_bytes:
            return
        known = KnownPayload(fmt, request, with_deadline(route, None), route.deadline - arrived, plan)
        known.nbytes = known_bytes(payload, request)
        known.where = (payload, encoding)
        self._payloads.put(known.where, known, known.nbytes)

    def keep_template(self, known: KnownPayload, template: HitTemplate) -> None:
        """Keep ``template`` as ``known``'s hit reply while ``known`` is remembered, its bytes
        counted in the memo's (which may evict the least recently used payloads)."""
        if self._payloads.get(known.where) is not known:
            return
        nbytes = known_bytes(known.where[0], known.request, template)
        if self._payloads.put(known.where, known, nbytes):
            known.nbytes = nbytes
            known.template = template

    def route(self, request: PlanRequest, backend: PlantBackend, arrived: float) -> tuple[RouteRequest, PlanKey]:
        """The checked RouteRequest (deadline ``arrived`` plus the request's timeout) and its
        plan-cache key; raises ServiceError as ``route_request`` does."""
        self._check_backend(backend)
        key = memo_key(request)
        known = self._routes.get(key) if key is not None else None
        if known is not None:
            route, plan, timeout = known
            return with_deadline(route, arrived + timeout), plan
        route = route_request(request, backend, self.settings, arrived)
        plan = self.key_of(backend, route)
        if key is not None:
            if len(self._routes) >= self.max_routes:
                self._routes = {}
            assert route.deadline is not None
            self._routes[key] = (route, plan, route.deadline - arrived)
        return route, plan
