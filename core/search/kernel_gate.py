"""Searches held until the search kernel is compiled elsewhere.

On a cold start (an empty numba cache) ``corridor serve`` answers station pairs from prepared
legs while a helper process compiles the search kernel into the numba cache
(``corridor.service.precompile``). A search asked for meanwhile must not compile the kernel in the
service's own process as well (tens of CPU seconds under the GIL, the same work twice): the
service ``hold``\\ s the gate and ``release``\\ s it once the kernel is in the cache (or the helper
failed), and ``HybridAStar.plan`` waits at the gate, within its deadline, before its first kernel
run. Outside such a start the gate is open and costs one ``Event.is_set``."""

from __future__ import annotations

import threading
import time

from ..errors import DEADLINE
from .params import PlanStatus, SearchResult

_open = threading.Event()
_open.set()
#: At most this long a search without a deadline waits (the helper's own compile limit).
LONGEST_WAIT_S = 600.0


def hold() -> None:
    """Close the gate: searches wait from now on until ``release``."""
    _open.clear()


def release() -> None:
    """Open the gate: waiting searches go on (and load the kernel from the numba cache)."""
    _open.set()


def held() -> bool:
    """True while searches wait."""
    return not _open.is_set()


def wait_open(deadline: float | None) -> float | None:
    """Seconds waited at the gate (0.0 when open), or None when ``deadline`` (a
    ``time.perf_counter()`` value) passed first."""
    if _open.is_set():
        return 0.0
    began = time.perf_counter()
    limit = LONGEST_WAIT_S if deadline is None else max(0.0, deadline - began)
    return time.perf_counter() - began if _open.wait(limit) else None


def still_compiling(t0: float) -> SearchResult:
    """The TIMEOUT of a search whose deadline passed at the closed gate."""
    return SearchResult(PlanStatus.TIMEOUT, None, 0, time.perf_counter() - t0,
                        "the search kernel is still being compiled (a cold start with an empty numba cache); "
                        "station pairs are answered from prepared legs meanwhile: try again in a few seconds",
                        reason=DEADLINE)
