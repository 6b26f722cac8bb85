"""Which plan queries are planned on the Zenoh thread that received them (no hand-off to a
worker): short plans, one at a time, only when nothing queues behind them.

Handing a query to a worker costs the wake-up of that thread and, on a loaded machine, the
Zenoh thread losing the CPU while it holds the GIL (docs/benchmarks.md, *issue23-thin*). A plan
on the Zenoh thread holds up the other traffic of that thread meanwhile (liveliness, the shares
probe, other queries), so it is allowed only when that costs at most one short plan:

- the plan is short (``short``): a roadmap station pair of a prepared plant, without obstacles
  of the request or the fleet state (its legs are the prepared ones: nothing is searched);
- no plan runs or waits in the pool (``WorkerPool.run_inline``): at most one Zenoh thread plans;
- the query did not come right after the previous plan callback ended (``IDLE_GAP_S``): a query
  that did was most likely queued on Zenoh's thread behind it, a burst, and goes to a worker;
- the request reserves nothing (``PlanAdmission._admit``): a reserved plan's schedule and grant
  (the reservation store) stay on a worker, as a reserved cache hit's do.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING

from corridor.core.request import Algorithm, RouteRequest

if TYPE_CHECKING:
    from .fleet_state import FleetStateHolder
    from .plant_backend import PlantBackend

#: Plan short queries on the Zenoh thread (see the module docstring); False: always a worker.
INLINE_PLANS = True
#: Seconds since the previous plan callback ended below which a query counts as queued behind it.
IDLE_GAP_S = 50e-6


def short(route: RouteRequest, fleet: FleetStateHolder, backend: PlantBackend) -> bool:
    """A plan of ``route`` needs no search: a roadmap station pair of a prepared plant (its legs
    are kept), no obstacles of the request or the fleet state."""
    return (
        route.algorithm is Algorithm.ROADMAP
        and isinstance(route.start, str)
        and isinstance(route.goal, str)
        and not route.obstacles
        and not fleet.obstacles
        and backend.prepared
    )


class InlineGate:
    """The inline decision of one plant's plan queryables: ``allows`` before admitting a query,
    ``ended`` when a plan callback returns (the clock of ``IDLE_GAP_S``)."""

    def __init__(self) -> None:
        self._ended = -1.0  # perf_counter when the last plan callback returned

    def allows(self, route: RouteRequest, fleet: FleetStateHolder, backend: PlantBackend, arrived: float) -> bool:
        """``route``, whose query arrived at ``arrived`` (perf_counter), may be planned on the
        Zenoh thread (``WorkerPool.run_inline`` still checks that the pool is idle)."""
        return INLINE_PLANS and arrived - self._ended >= IDLE_GAP_S and short(route, fleet, backend)

    def ended(self) -> None:
        """A plan callback returned now."""
        self._ended = time.perf_counter()
