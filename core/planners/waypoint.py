"""Algorithm 2, Waypoints Hybrid A* (docs/planners.md, waypoint): legs chained through one
waypoint region per opening of the zone route, and its fewest-manoeuvres search (step 2: the
plan without the waypoint(s) of a leg that needs cusps)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..path import Path
from ..request import Pose
from ..search import PlanStatus, SearchResult
from .context import Context
from .fewest import IMPROVEMENT_ROUNDS, Candidate, Ends, better, forced_cusps, gear_changes, plan_cost
from .free_ends import free_pose
from .join import StartLegManoeuvresError, first_free_leg
from .legs import LegFailedError, leg_or_fail
from .poses import pose3
from .results import Plan
from .route_nodes import RouteNode, zone_sequence

#: Room kept beside the vehicle in an opening (m) and the largest waypoint disc radius (m).
OPENING_MARGIN, MAX_WAYPOINT_RADIUS = 0.1, 1.0


@dataclass(slots=True)
class WaypointCandidate(Candidate):
    """A plan through the waypoints ``keep`` (indices of the openings), and the waypoints its legs reached."""

    keep: list[int]
    reached: list[Pose]


def waypoint_middle(ctx: Context, route: list[RouteNode], detach: Pose, attach: Pose, ends: Ends) -> Plan:
    """Algorithm 2: Hybrid A* chained through waypoints at the midpoints of the openings between
    consecutive zones, ending exactly at the attachment pose. Each waypoint is a goal region: a
    disc along the opening (``waypoint_radius``) and a heading window of the plant's waypoint
    heading tolerance. When a leg needs cusps, plans without that leg's waypoints are tried and
    the cheapest is kept (cost as for ``roadmap``)."""
    plant = ctx.inputs.plant
    zones = zone_sequence(route)
    pairs = list(zip(zones, zones[1:], strict=False))
    waypoints = [plant.waypoint(a, b) for a, b in pairs]
    keep = list(range(len(pairs)))
    pieces, reached = waypoint_legs(ctx, zones, pairs, waypoints, keep, detach, attach)
    cusps = [gear_changes(p.poses, into_lane=False) for p in pieces]
    if not (any(cusps) and plant.fewest_manoeuvres) or free_pose(ctx, detach) or free_pose(ctx, attach):
        # (with a free end every plan without a waypoint is searched afresh: the request's one
        # alternative is free_ends.hybrid_astar_if_fewer_cusps)
        return Plan(pieces, waypoints=reached)
    forced = forced_cusps(ends)
    cost, n_cusps = plan_cost(ctx, pieces, ends)
    best = WaypointCandidate(cost, n_cusps, pieces, keep, reached)
    for _ in range(IMPROVEMENT_ROUNDS):
        if not any(cusps):
            break
        improved = False
        keep = best.keep
        dropped = set()
        for leg, n in enumerate(cusps):
            if n:
                dropped |= {k for k in (leg - 1, leg) if 0 <= k < len(keep)}
        for drop in sorted(dropped):
            if best.cusps <= forced:
                break
            cand = [w for k, w in enumerate(keep) if k != drop]
            try:
                cand_pieces, cand_reached = waypoint_legs(ctx, zones, pairs, waypoints, cand, detach, attach)
            except LegFailedError:
                continue
            cost, n_cusps = plan_cost(ctx, cand_pieces, ends)
            if better(cost, n_cusps, best):
                best, improved = WaypointCandidate(cost, n_cusps, cand_pieces, cand, cand_reached), True
                cusps = [gear_changes(p.poses, into_lane=False) for p in cand_pieces]
        if not improved:
            break
    if len(best.keep) < len(pairs):
        skipped = [f"{a}|{b}" for k, (a, b) in enumerate(pairs) if k not in best.keep]
        alternative = "without waypoint(s) " + ", ".join(skipped)
        ctx.log.notes.append(f"fewest manoeuvres: {alternative} ({best.cusps} cusps, cost {best.cost:.1f} m)")
        return Plan(best.pieces, alternative, best.reached)
    return Plan(best.pieces, waypoints=best.reached)


def waypoint_radius(ctx: Context, a: str, b: str) -> float:
    """Radius of the goal disc at the a|b opening: how far the vehicle may pass off the opening's
    midpoint and still fit through it (half the width left beside the vehicle), at most 1 m."""
    inp = ctx.inputs
    plant = inp.plant
    if plant.waypoint_position_tolerance is not None:
        return float(plant.waypoint_position_tolerance)
    op = plant.opening(a, b)
    half_width = float(np.max(np.abs(inp.profile.vehicle.footprint[:, 1])))
    return float(min(max(0.5 * op.width - half_width - OPENING_MARGIN, 0.0), MAX_WAYPOINT_RADIUS))


def waypoint_legs(
    ctx: Context,
    zones: list[str],
    pairs: list[tuple[str, str]],
    waypoints: list[Pose],
    keep: list[int],
    detach: Pose,
    attach: Pose,
) -> tuple[list[Path], list[Pose]]:
    """Legs detachment -> kept waypoints (regions) -> attachment; and the waypoint each waypoint leg reached."""
    plant = ctx.inputs.plant
    tol = plant.waypoint_heading_tolerance
    pieces: list[Path] = []
    reached: list[Pose] = []
    cursor, cursor_name = detach, "detachment"
    for i, k in enumerate(keep):
        a, b = pairs[k]
        label = f"{cursor_name}>waypoint {a}|{b}"
        corridor = b if plant.zones[b].kind == "corridor" else a if plant.zones[a].kind == "corridor" else None
        free_start = ctx.free_goal_gives_way and free_pose(ctx, detach)  # (not on a ranked zone route)
        if i == 0 and free_start:
            path = first_free_leg(ctx, cursor, waypoints[k], tol, label, corridor, waypoint_radius(ctx, a, b))
        else:
            path = leg_or_fail(ctx, cursor, waypoints[k], tol, label, i, corridor, waypoint_radius(ctx, a, b))
            if free_start and gear_changes(path.poses, into_lane=False):
                raise StartLegManoeuvresError(label, SearchResult(PlanStatus.OK, None, 0, 0.0), i, corridor,
                                              f"leg {label!r} manoeuvres")
        pieces.append(path)
        cursor, cursor_name = pose3(path.poses[-1]), f"waypoint {a}|{b}"
        reached.append(waypoints[k])
    label = f"{cursor_name}>attachment"
    last_corridor = zones[-2] if len(zones) > 1 and plant.zones[zones[-2]].kind == "corridor" else None
    exhaustive = not ctx.free_goal_gives_way or plant.is_fixed_pose(attach)  # (else: zoned.plan_zoned)
    pieces.append(leg_or_fail(ctx, cursor, attach, 0.0, label, len(keep), last_corridor, 0.0, exhaustive))
    return pieces, reached
