"""One plan query on its way through the service: the Zenoh query, its format and arrival times,
the decoded wire request, its core RouteRequest and plan-cache key, and the client it is counted against for
fair admission (``client_key``). It is answered at most once (``claim``)."""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from typing import Any

from corridor.core.request import RouteRequest
from corridor.schemas.wire import PlanRequest

from .cache import PlanKey
from .codec import Format

#: The bucket of requests that name no client (see ``client_key``).
ANONYMOUS = "anonymous"


@dataclass(eq=False, slots=True)
class PlanQuery:
    """``arrived`` is ``time.perf_counter()`` at arrival (deadlines and timing use this clock),
    ``received_at`` the Unix time for records; ``route`` is set once the adapter accepted the
    request."""

    query: Any
    fmt: Format
    arrived: float
    received_at: float
    decode_ms: float = 0.0
    request: PlanRequest | None = None
    route: RouteRequest | None = None
    plan_key: PlanKey | None = None
    _done: bool = False
    _claims: itertools.count = field(default_factory=itertools.count, repr=False)

    @property
    def algorithm(self) -> str:
        """The requested algorithm ('' before the request was decoded)."""
        return self.request.algorithm if self.request is not None else ""

    @property
    def request_id(self) -> str | None:
        return self.request.request_id if self.request is not None else None

    @property
    def deadline(self) -> float:
        """The absolute perf_counter deadline (the arrival time until the request is accepted)."""
        route = self.route
        return route.deadline if route is not None and route.deadline is not None else self.arrived

    @property
    def answered(self) -> bool:
        """True once some caller claimed the reply."""
        return self._done

    @property
    def client(self) -> str:
        """The key this request is admitted under (see ``client_key``)."""
        return client_key(self.query, self.request)

    def claim(self) -> bool:
        """True exactly once: the caller answers the query; later callers must not."""
        if next(self._claims):  # atomic: one C call under the GIL
            return False
        self._done = True
        return True


def client_key(query: Any, request: PlanRequest | None) -> str:
    """Who a plan request counts against for fair admission: the querier's ``source_info``
    when it set one (a plain zenoh 1.x ``session.get`` leaves it None), else the ``request_id``
    prefix before the first ':' or '/' (``"agv7:1234"`` -> ``"id:agv7"``), else the vehicle
    profile (``"vehicle:forklift"``), else one shared ``"anonymous"`` bucket. Not authenticated:
    a client choosing ids freely can spread over buckets (docs/service.md)."""
    source = getattr(query, "source_info", None)
    source_id = getattr(source, "source_id", None) if source is not None else None
    if source_id is not None:
        return f"source:{getattr(source_id, 'zid', source_id)}"
    if request is not None:
        rid = request.request_id or ""
        cut = min((i for i in (rid.find(":"), rid.find("/")) if i > 0), default=-1)
        if cut > 0:
            return "id:" + rid[:cut]
        if request.vehicle:
            return "vehicle:" + request.vehicle
    return ANONYMOUS


def columns_read(request: PlanRequest, cached: bool) -> bool:
    """A reply's sampled poses (``path``) are read: the plan is ``cached`` (a later request may
    ask for them), the request asks for them, or it is timed, reserved or a VDA 5050 order."""
    return (cached or request.poses != "none" or request.vda5050 is not None or request.reserve
            or request.depart_at is not None)
