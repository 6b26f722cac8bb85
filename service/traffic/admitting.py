"""How plan admission hands reserved requests to the traffic desk: a reserved cache hit runs on a
worker (its schedule is real work, not for the Zenoh thread), and a reserved plan's query is
claimed before its schedule is granted, so no ``timeout`` reply can follow a grant."""

from __future__ import annotations

import logging
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from ..outcome import PlanOutcome
from ..replies import error_reply, internal_error
from ..workers import Job
from .reserved import needs_reserving, reserved_outcome

if TYPE_CHECKING:
    from ..cache import CachedPlan
    from ..fleet_state import FleetStateHolder
    from ..plan_query import PlanQuery
    from ..plant_backend import PlantBackend
    from .reserved import TrafficDesk

log = logging.getLogger("corridor.service")


def hit_job(pq: PlanQuery, entry: CachedPlan, answer: Callable[[PlanQuery, PlanOutcome], Any],
            stop: Callable[..., None]) -> Job:
    """The worker job answering a reserved request whose path the plan cache holds (``stop``:
    the admission's ``_stop(pq, key, reason, waited, running)``)."""
    return Job(run=lambda waited: answer(pq, PlanOutcome.planned(entry, "hit", waited * 1000.0)),
               stop=lambda reason, waited, running: stop(pq, None, reason, waited, running),
               deadline=pq.deadline, client=pq.client)


def claim_and_encode(desk: TrafficDesk | None, fleet: FleetStateHolder, backend: PlantBackend, pq: PlanQuery,
                     outcome: PlanOutcome, encode: Callable[[PlanOutcome], bytes]) -> tuple[PlanOutcome, bytes] | None:
    """The outcome and reply bytes of ``pq``, which the caller then sends; None when another
    reply claimed the query. Any query: encoded, then claimed. A reserved plan to schedule (with
    a ``desk``): claimed first (nothing is scheduled when that fails), then scheduled and granted
    (the zone-route alternatives ``desk.alternatives`` holds for its pair compared when it would
    wait) and encoded; nothing is granted past the query's deadline (a ``timeout`` error outcome
    instead), and a fault in scheduling or encoding is answered as an ``internal`` error."""
    if desk is None or not needs_reserving(pq, outcome):
        data = encode(outcome)
        return (outcome, data) if pq.claim() else None
    if not pq.claim():
        return None
    try:
        others = lambda now: desk.alternatives.ready(backend, fleet, pq.route, now)  # noqa: E731
        outcome = reserved_outcome(desk, pq, outcome, backend, others)
        return outcome, encode(outcome)
    except Exception as exc:  # noqa: BLE001 - the claimed query still gets one reply
        log.exception("internal error scheduling a reserved plan")
        failed = PlanOutcome.failed(error_reply(internal_error(exc), pq.algorithm, backend.plant),
                                    outcome.queue_ms, outcome.plan_ms)
        return failed, encode(failed)
