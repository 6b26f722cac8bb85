"""How plan admission hands reserved requests to the traffic desk: a reserved cache hit runs on a
worker (its schedule is real work, not for the Zenoh thread), and a reserved plan's query is
claimed before its schedule is granted, so no ``timeout`` reply can follow a grant."""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from ..outcome import PlanOutcome
from ..workers import Job
from .reserved import reserved_outcome

if TYPE_CHECKING:
    from ..cache import CachedPlan
    from ..fleet_state import FleetStateHolder
    from ..plan_query import PlanQuery
    from ..plant_backend import PlantBackend
    from .reserved import TrafficDesk


def hit_job(pq: PlanQuery, entry: CachedPlan, answer: Callable[[PlanQuery, PlanOutcome], Any],
            stop: Callable[..., None]) -> Job:
    """The worker job answering a reserved request whose path the plan cache holds (``stop``:
    the admission's ``_stop(pq, key, reason, waited, running)``)."""
    return Job(run=lambda waited: answer(pq, PlanOutcome.planned(entry, "hit", waited * 1000.0)),
               stop=lambda reason, waited, running: stop(pq, None, reason, waited, running),
               deadline=pq.deadline, client=pq.client)


def claim_and_reserve(desk: TrafficDesk, fleet: FleetStateHolder, backend: PlantBackend, pq: PlanQuery,
                      outcome: PlanOutcome) -> PlanOutcome | None:
    """Claim ``pq`` (None when another reply claimed it: nothing is scheduled), then schedule and
    grant its plan (the zone-route alternatives ``desk.alternatives`` holds for its pair compared when it would
    wait); nothing is granted past the query's deadline (a ``timeout`` error outcome instead)."""
    if not pq.claim():
        return None
    return reserved_outcome(desk, pq, outcome, backend, lambda: desk.alternatives.ready(backend, fleet, pq.route))
