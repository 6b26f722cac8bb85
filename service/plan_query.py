"""One plan query on its way through the service: the Zenoh query, its format and arrival times,
the decoded wire request and its core RouteRequest. It is answered at most once (``claim``)."""

from __future__ import annotations

import threading
from dataclasses import dataclass, field
from typing import Any

from corridor.core.request import RouteRequest
from corridor.schemas.wire import PlanRequest

from .codec import Format


@dataclass(eq=False)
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
    _done: bool = False
    _lock: threading.Lock = field(default_factory=threading.Lock, repr=False)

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

    def claim(self) -> bool:
        """True exactly once: the caller answers the query; later callers must not."""
        with self._lock:
            if self._done:
                return False
            self._done = True
            return True
