"""The zone-route alternatives of a roadmap or waypoint request as separate paths (for the traffic
scheduler, ``corridor.core.traffic.schedule.alternatives``, which keeps the earliest arrival)."""

from __future__ import annotations

from ..plant import Plant
from ..request import Algorithm, RouteRequest
from .results import LegCache, RouteResult
from .route import plan_route


def zone_route_paths(plant: Plant, request: RouteRequest, count: int = 3, *, leg_cache: LegCache | None = None
                     ) -> list[RouteResult]:
    """The ok results of ``request`` planned as usual (the shortest zone route, with the
    fewest-manoeuvre alternatives) and along each of the next ``count - 1`` shortest zone routes
    (``plan_route(..., route_rank=k)``); every path validated like any plan. ``hybrid_astar``
    requests and plants without zones: the one plan."""
    first = plan_route(plant, request, leg_cache=leg_cache)
    out = [first] if first.ok else []
    if request.algorithm is Algorithm.HYBRID_ASTAR or not plant.has_zones:
        return out
    for rank in range(1, max(count, 1)):
        result = plan_route(plant, request, leg_cache=leg_cache, route_rank=rank)
        if result.ok:
            out.append(result)
        elif result.error is not None and getattr(result.error, "field", None) == "route_rank":
            break
    return out
