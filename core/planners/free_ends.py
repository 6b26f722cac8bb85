"""Fleet-shaped requests (docs/planners.md, Free poses): a start or goal that is a free pose, not
a station. Its leg to or from the roadmap is a fresh search, so the fewest-manoeuvres
alternatives that would re-plan it (other lane entries, other zone routes, one free stretch) are
replaced by one bounded alternative: Hybrid A*'s own plan from the start to the goal pose, taken
when it has fewer cusps. A reverse arrival at a free goal is a forced cusp; a leg to a free goal
that stalls forward and reversed gives way to Hybrid A*'s own plan."""

from __future__ import annotations

import math

import numpy as np

from ..path import Path
from ..reeds_shepp import all_paths
from ..reeds_shepp_path import SEG_S, ReedsSheppPath, sample_path
from ..request import Pose
from ..search.runs import STALLED
from .context import Context
from .endpoints import Endpoint
from .fewest import NO_ENDS, Ends, forced_cusps, gear_sequence_cusps, plan_cost
from .legs import LegFailedError, run_leg
from .poses import pose3
from .results import LegKey, Plan

#: The alternative of a plan replaced by Hybrid A*'s own plan.
FREE_START_TO_GOAL = "free Hybrid A* from the start to the goal pose (hybrid_astar's plan)"
#: The label of that leg.
FREE_LEG_LABEL = "start>goal (free)"
#: The reach test (``blocked_stretch``) samples its Reeds-Shepp path every this many metres: a
#: coarser look than the search's (it only decides which search to run, no path is returned).
REACH_STEP = 0.2


def free_pose(ctx: Context, pose: Pose) -> bool:
    """True when ``pose`` (a detachment or attachment pose) is no fixed pose of the plant: a leg
    from or to it is searched afresh for each request, never prepared."""
    return not ctx.inputs.plant.is_fixed_pose(pose)


def has_free_end(s: Endpoint, g: Endpoint) -> bool:
    """True when the start or the goal is a free pose rather than a station."""
    return s.station is None or g.station is None


def preferred_gears(ctx: Context, a: Pose, b: Pose) -> tuple[float, ...]:
    """The signed segment lengths (negative: reverse) of the Reeds-Shepp path from ``a`` to ``b``
    that the search's own costs prefer (the profile's reverse, turning and cusp penalties;
    obstacles ignored); empty when there is none."""
    best = preferred_reeds_shepp(ctx, a, b)[1]
    return best.lengths if best is not None else ()


def preferred_reeds_shepp(ctx: Context, a: Pose, b: Pose) -> tuple[float, ReedsSheppPath | None]:
    """(the shortest Reeds-Shepp length from ``a`` to ``b``, a lower bound of any path the search
    drives between them; the candidate the search's own costs prefer: reverse, turning and cusp
    penalties, obstacles ignored; None when there is none)."""
    prof = ctx.inputs.profile
    params = prof.params
    best_cost, best, shortest = math.inf, None, math.inf
    for rs in all_paths(a, b, prof.vehicle.min_turning_radius):
        shortest = min(shortest, rs.length)
        cost = params.cusp_penalty * rs.cusps
        for seg, length in zip(rs.types, rs.lengths, strict=True):
            cost += abs(length) * (params.reverse_penalty if length < 0 else 1.0) * (
                1.0 if seg == SEG_S else params.non_straight_penalty)
        if cost < best_cost:
            best_cost, best = cost, rs
    return (0.0 if shortest == math.inf else shortest), best


def reeds_shepp_free(ctx: Context, a: Pose, path: ReedsSheppPath | None) -> bool:
    """True when the Reeds-Shepp ``path`` from ``a`` is collision-free for the request's checker
    (``blocked_stretch`` 0): the search's analytic expansion can join there at once or after a
    few expansions."""
    return blocked_stretch(ctx, a, path) == 0.0


def blocked_stretch(ctx: Context, a: Pose, path: ReedsSheppPath | None) -> float:
    """How much of the Reeds-Shepp ``path`` from ``a`` (sampled every ``REACH_STEP``) lies
    between its first and last pose in collision for the request's checker, in metres of arc:
    0 when it is free, infinite when there is no path. A short stretch is passed by a small
    deviation; a long one (the vehicle faces a wall, or the path cuts through a machine) needs
    a manoeuvre."""
    if path is None:
        return float("inf")
    prof = ctx.inputs.profile
    poses = sample_path(a, path, prof.vehicle.min_turning_radius, REACH_STEP)
    hits = ctx.inputs.checker.path_collisions(poses)
    if not len(hits):
        return 0.0
    span = poses[int(hits[0]): int(hits[-1]) + 1]
    return float(np.hypot(np.diff(span[:, 0]), np.diff(span[:, 1])).sum())


def start_leg_turns(ctx: Context, detach: Pose, joins: Pose, goal: Pose, forced: int) -> bool:
    """The cheap cusp decision for a free start: True when the preferred Reeds-Shepp path
    (``preferred_gears``) from ``detach`` to the pose ``joins`` where the plan joins the roadmap
    drives in reverse (obstacles only add manoeuvres: the start leg turns the vehicle round, or
    arrives reversing where the plan goes on forward, and the plan would have more cusps than its
    ends force), or when the ends force a cusp and the preferred one from ``detach`` straight to
    ``goal`` is driven in reverse all the way (the vehicle stands to back into the dock at once).
    Then Hybrid A*'s own plan is the plan (``free_start_plan``)."""
    if any(length < 0 for length in preferred_gears(ctx, detach, joins)):
        return True
    straight = preferred_gears(ctx, detach, goal)
    return forced > 0 and bool(straight) and all(length < 0 for length in straight)


def free_start_plan(ctx: Context, s: Endpoint, g: Endpoint, route,
                    why: str = "the start leg turns round") -> Plan | None:
    """Hybrid A*'s own plan from the start to the goal pose, taken at once for a start whose leg
    to the roadmap turns the vehicle round (``start_leg_turns``) or whose route has no lanes or
    waypoints (its one leg is that search): one search instead of the start leg and then this
    search. None when that search finds nothing (the roadmap plan follows)."""
    try:
        return hybrid_astar_plan(ctx, s, g, route, why)
    except LegFailedError as fail:
        remember_failure(ctx, s, g, fail)
        return None


def remember_failure(ctx: Context, s: Endpoint, g: Endpoint, fail: LegFailedError) -> None:
    """Keep Hybrid A*'s failed search from the start to the goal pose in the request's memo:
    ``legs.run_leg`` answers a later ask for it (``hybrid_astar_if_fewer_cusps``) with the same
    failure instead of searching it again."""
    inp = ctx.inputs
    key = LegKey(inp.plant.version, inp.profile.name, pose3(s.pose), pose3(g.pose), 0.0, inp.digest, 0.0)
    ctx.memo[key] = fail.result


def hybrid_astar_plan(ctx: Context, s: Endpoint, g: Endpoint, route, why: str) -> Plan:
    """Hybrid A*'s own plan from the start to the goal pose (the search ``hybrid_astar`` runs for
    this request), a note saying ``why`` it is the plan; raises LegFailedError."""
    free = [run_leg(ctx, s.pose, g.pose, 0.0, FREE_LEG_LABEL, 0)]
    _, cusps = plan_cost(ctx, free, NO_ENDS)
    ctx.log.notes.append(f"fewest manoeuvres: {FREE_START_TO_GOAL} ({cusps} cusps; {why})")
    return Plan(free, FREE_START_TO_GOAL, (), route)


def stalled_free_goal(ctx: Context, g: Endpoint, fail: LegFailedError) -> bool:
    """True when ``fail`` is a leg to the free goal pose that gave way when its forward search
    and its bounded reversed search stalled (``Context.free_goal_gives_way``): the goal is one
    only a few exact poses reach, and Hybrid A*'s own plan, searched from the start
    (``hybrid_astar_plan``), replaces the plan rather than the leg searching on from a lane end to
    the iteration limit."""
    return ctx.free_goal_gives_way and g.station is None and fail.result.reason == STALLED


def reverse_arrival_cusps(ctx: Context, g: Endpoint, pieces: list[Path]) -> int:
    """1 when the plan drives a corridor lane (forward, as lanes are driven) and then arrives at
    a free goal pose reversing (its last leg ends in reverse gear): the cusp the lanes and that
    arrival force, counted like the one a reverse entry path forces at a station
    (``fewest.forced_cusps``), so that it alone does not cost the request a second,
    whole-distance search for Hybrid A*'s plan; else 0 (waypoint's plans drive no lanes)."""
    if g.station is not None or not free_pose(ctx, g.pose) or not pieces or len(pieces[-1].poses) < 2:
        return 0
    if pieces[-1].poses[-2, 3] >= 0:
        return 0
    return int(any(p.parts and p.parts[0].kind == "corridor" for p in pieces[:-1]))


def hybrid_astar_if_fewer_cusps(ctx: Context, s: Endpoint, g: Endpoint, plan: Plan, ends: Ends) -> Plan:
    """The fewest-manoeuvres alternative of a request with a free end: when ``plan`` has more
    cusps than its fixed ends (and a reverse arrival at a free goal, ``reverse_arrival_cusps``)
    force, one Hybrid A* search from the start to the goal pose (the
    search ``hybrid_astar`` runs for this request, so the leg cache shares it), taken when it has
    fewer cusps. Its cost is one plain Hybrid A* plan, where re-planning the free leg for every
    lane entry and zone route cost several."""
    forced = forced_cusps(ends) + reverse_arrival_cusps(ctx, g, plan.pieces)
    if not ctx.inputs.plant.fewest_manoeuvres or gear_sequence_cusps(plan.pieces) <= forced:
        return plan
    try:
        free = [run_leg(ctx, s.pose, g.pose, 0.0, FREE_LEG_LABEL, 0)]
    except LegFailedError:
        return plan
    _, cusps = plan_cost(ctx, plan.pieces, NO_ENDS)
    free_cost, free_cusps = plan_cost(ctx, free, NO_ENDS)
    if free_cusps >= cusps:
        return plan
    ctx.log.notes.append(f"fewest manoeuvres: {FREE_START_TO_GOAL} ({free_cusps} cusps, cost {free_cost:.1f} m)")
    return Plan(free, FREE_START_TO_GOAL, (), plan.route)
