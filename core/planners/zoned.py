"""``roadmap`` and ``waypoint`` on a zoned plant (docs/planners.md, roadmap steps 1-6 and Request
obstacles): exit and entry paths, start and goal areas, the zone route (Dijkstra), re-routing
round corridors that request obstacles block or next to a leg that failed, and the
fewest-manoeuvre alternatives over the whole plan."""

from __future__ import annotations

import time
from dataclasses import replace

from ..errors import UNREACHABLE, InputError, NoPathError
from ..path import Path
from ..plant import EndHeading
from ..request import Algorithm, Pose
from ..search import PlanStatus
from .alternatives import dock_to_dock_if_cheaper, other_routes_if_cheaper, plan_between
from .context import Context
from .endpoints import Endpoint, find_entry_path, find_exit_path
from .fewest import Ends, cusp_price, forced_cusps
from .free_ends import (
    FREE_START_TO_GOAL,
    free_start_plan,
    has_free_end,
    hybrid_astar_if_fewer_cusps,
    hybrid_astar_plan,
    stalled_free_goal,
    start_leg_turns,
)
from .join import StartLegManoeuvresError, joined_plan, joins_at_best_entry
from .legs import LegFailedError
from .results import Plan
from .roadmap import route_plan
from .route_nodes import zone_sequence

#: Zone routes tried with request obstacles: the first, and up to three re-routes round the
#: corridor next to a failed leg.
REROUTE_ATTEMPTS = 4


def plan_zoned(ctx: Context, s: Endpoint, g: Endpoint, algorithm: Algorithm, route_rank: int = 0) -> Plan:
    """The plan of ``algorithm`` (``roadmap`` or ``waypoint``) from ``s`` to ``g``: exit path,
    the legs and corridor parts of the zone route, entry path; ``route_rank`` > 0: along the
    rank-th next shortest zone route instead, without the fewest-manoeuvre alternatives (the
    traffic scheduler's zone-route alternatives, ``route_alternatives.zone_route_paths``).
    Raises LegFailedError (the last failure when re-routing did not help), NoPathError (no zone
    route) or InputError (an end in no zone)."""
    inp, log = ctx.inputs, ctx.log
    plant = inp.plant
    phases, notes = log.phases, log.notes
    ctx = replace(ctx, free_goal_gives_way=not route_rank)  # a ranked route stays that route
    t0 = time.perf_counter()
    exit_path, detach = find_exit_path(ctx, s)
    entry_path, attach = find_entry_path(ctx, g)
    if s.station is not None and exit_path is not None:
        start_area = s.station.start_area
    else:
        start_area = plant.area_of(detach[0], detach[1])
    if g.station is not None and entry_path is not None:
        goal_area = g.station.goal_area
    else:
        goal_area = plant.area_of(attach[0], attach[1])
    if start_area is None:
        raise InputError("start", s.station.id if s.station else s.pose, f"{s.label}: pose {detach} is in no zone")
    if goal_area is None:
        raise InputError("goal", g.station.id if g.station else g.pose, f"{g.label}: pose {attach} is in no zone")
    phases["area_lookup"] = (time.perf_counter() - t0) * 1000.0
    banned = _blocked_chains(ctx)
    if banned:
        notes.append(
            "corridor segments blocked by obstacles: " + ", ".join(f"{c} {a}>{b}" for c, a, b in sorted(banned))
        )
    ends: Ends = (exit_path, entry_path)
    last_failure: LegFailedError | None = None
    headings = _end_headings(ctx, detach, attach)
    for _ in range(REROUTE_ATTEMPTS if inp.digest else 1):
        t0 = time.perf_counter()
        route = _ranked_route(plant, start_area, goal_area, banned, headings, route_rank)
        replace_by_ha: set = set()
        if route is None and banned and not route_rank:
            route = plant.route(start_area, goal_area, (), headings)
            if route is not None:
                replace_by_ha = {n for n in route if n in banned}
                notes.append(
                    "no route avoids the blocked corridors; Hybrid A* replaces "
                    + ", ".join(f"{c} {a}>{b}" for c, a, b in sorted(replace_by_ha))
                )
        phases["dijkstra"] = phases.get("dijkstra", 0.0) + (time.perf_counter() - t0) * 1000.0
        if route is None:
            if last_failure is not None:
                raise last_failure
            if route_rank:
                raise NoPathError(
                    "route_rank",
                    route_rank,
                    f"zone {goal_area} has fewer than {route_rank + 1} zone routes from zone {start_area}",
                )
            raise NoPathError(
                "goal",
                g.station.id if g.station else g.pose,
                f"zone {goal_area} cannot be reached from zone {start_area}",
                UNREACHABLE,
            )
        log.tried_route = zone_sequence(route)
        joins = joins_at_best_entry(ctx, s, g, algorithm is Algorithm.ROADMAP, route_rank, replace_by_ha)
        joins_at = None if joins or route_rank or s.station is not None or not plant.fewest_manoeuvres else (
            _join_pose(ctx, algorithm, route, replace_by_ha, attach))
        if joins_at is not None and (
            joins_at is attach or start_leg_turns(ctx, detach, joins_at, g.pose, forced_cusps(ends))
        ):
            why = "the zone route has no lanes or waypoints" if joins_at is attach else "the start leg turns round"
            plan = free_start_plan(ctx, s, g, log.tried_route, why)
            if plan is not None:
                keep_records_of(ctx, plan.pieces)
                return plan
        try:
            if joins:  # (join.py: the best lane entry, or Hybrid A*'s own plan)
                middle = joined_plan(ctx, s, g, route, detach, attach, ends, log.tried_route)
            else:
                middle = plan_between(ctx, algorithm, route, detach, attach, replace_by_ha, ends)
        except StartLegManoeuvresError as manoeuvres:  # (waypoint's first leg from a free start)
            plan = free_start_plan(ctx, s, g, log.tried_route, manoeuvres.why)
            if plan is not None:
                keep_records_of(ctx, plan.pieces)
                return plan  # (else: the waypoint plan, its first leg uncapped)
            middle = plan_between(replace(ctx, free_goal_gives_way=False), algorithm, route, detach, attach,
                                  replace_by_ha, ends)
        except LegFailedError as fail:
            if stalled_free_goal(ctx, g, fail):
                plan = hybrid_astar_plan(ctx, s, g, log.tried_route, f"leg {fail.label!r} stalled")
                keep_records_of(ctx, plan.pieces)
                return plan
            last_failure = fail
            culprit = fail.corridor
            if not inp.digest or culprit is None:
                raise
            banned |= {key for key in plant.chains if key[0] == culprit}
            notes.append(f"leg {fail.label!r} failed; re-routing around corridor {culprit}")
            continue
        if middle.alternative == FREE_START_TO_GOAL:  # the whole path already
            keep_records_of(ctx, middle.pieces)
            return middle
        pieces = ([exit_path] if exit_path else []) + middle.pieces + ([entry_path] if entry_path else [])
        plan = Plan(pieces, middle.alternative, middle.waypoints, log.tried_route)
        if route_rank or has_free_end(s, g):
            if not route_rank:  # a ranked route stays that route: it is one of the scheduler's alternatives
                plan = hybrid_astar_if_fewer_cusps(ctx, s, g, plan, ends)
            keep_records_of(ctx, plan.pieces)
            return plan
        plan = dock_to_dock_if_cheaper(ctx, s, g, plan)
        if not replace_by_ha:
            areas = (start_area, goal_area, banned, headings)
            plan = other_routes_if_cheaper(ctx, algorithm, route, plan, areas, ends, detach, attach)
        keep_records_of(ctx, plan.pieces)
        return plan
    assert last_failure is not None
    raise last_failure


def _ranked_route(plant, start_area: str, goal_area: str, banned: set, headings, rank: int):
    """The shortest zone route (``Plant.route``), or for ``rank`` > 0 the rank-th next one (None when
    there are not that many)."""
    if not rank:
        return plant.route(start_area, goal_area, banned, headings)
    found = plant.routes(start_area, goal_area, rank + 1, banned, headings)
    return found[rank] if len(found) > rank else None


def _join_pose(ctx: Context, algorithm: Algorithm, route: list, replace_by_ha: set, attach: Pose) -> Pose:
    """Where the plan's first leg from the detachment pose goes: roadmap's first lane pose (its
    first assembly step), waypoint's first waypoint; the attachment pose when there is none."""
    plant = ctx.inputs.plant
    if algorithm is Algorithm.ROADMAP:
        first = route_plan(plant, route, replace_by_ha).steps[0]
        return attach if first.goal is None else first.goal
    zones = zone_sequence(route)
    return plant.waypoint(zones[0], zones[1]) if len(zones) > 1 else attach


def _blocked_chains(ctx: Context) -> set[tuple[str, str, str]]:
    inp = ctx.inputs
    if not inp.digest:
        return set()
    return {key for key, chain in inp.plant.chains.items() if not inp.checker.path_free(chain.poses)}


def _end_headings(ctx: Context, detach: Pose, attach: Pose) -> tuple[EndHeading, EndHeading]:
    """The detachment and attachment poses for the zone route, which prices (by ``cusp_price``)
    leaving a start's corridor behind its heading and entering a goal's corridor ahead of it."""
    price = cusp_price(ctx)
    return EndHeading(detach[0], detach[1], detach[2], price), EndHeading(attach[0], attach[1], attach[2], price)


def keep_records_of(ctx: Context, pieces: list[Path]) -> None:
    """Keep the leg records of the legs in the returned plan (alternatives tried and discarded are
    dropped), one per leg, in driving order."""
    legs = ctx.log.legs
    by_label = {rec.label: rec for rec in legs if rec.status is PlanStatus.OK}
    labels = [p.parts[0].label for p in pieces if p.parts and p.parts[0].kind == "hybrid_astar"]
    legs[:] = [by_label[label] for label in labels if label in by_label]
