"""Joining the roadmap from a free start pose at the best lane entry (docs/planners.md, *Joining
the roadmap from a free start*): the candidate entries are the first lane of the zone route
entered at its first node or one or two nodes later; each costs its start leg plus its prepared
rest (lanes, legs between fixed poses, the entry path), priced like every fewest-manoeuvres
comparison (length + a cusp price per cusp, ``fewest.plan_cost``). Candidates are searched in
the order of a cheap lower bound (the obstacle-free Reeds-Shepp length of the start leg plus the
rest), and the search stops once no remaining candidate can beat the best found, or the best has
no more cusps than its ends force. Start legs are searched with at most ``START_LEG_EXPANSIONS``
expansions. A route without lanes, a start whose leg to every entry would drive in reverse, and a
start leg cut off by that cap take Hybrid A*'s own plan at once (one search); so does waypoint's
first leg from a free start when it is cut off or manoeuvres (``first_free_leg``)."""

from __future__ import annotations

import weakref
from dataclasses import dataclass, replace

import numpy as np

from ..errors import ITERATION_LIMIT
from ..path import Path
from ..request import Pose
from ..search import HybridAStar, PlanStatus, SearchResult
from .assembly import LegStep, PieceStep, Step, assembly_steps, run_steps
from .context import Context
from .endpoints import Endpoint
from .fewest import COST_TOL, Ends, forced_cusps, gear_changes, plan_cost
from .free_ends import blocked_stretch, free_start_plan, preferred_gears, preferred_reeds_shepp, reeds_shepp_free
from .legs import LegFailedError, leg_or_fail
from .poses import pose3
from .results import PLANNED, Plan
from .roadmap import ITEM_BYTES, ROUTE_PLAN_BYTES, RoutePlan, roadmap_middle, route_plan
from .route_nodes import RouteNode

#: Entries of the first lane tried besides its first node: one and two nodes later.
LATER_NODES = 2
#: At most this many start legs are searched for one request.
MAX_JOIN_SEARCHES = 3
#: A start leg that needs more expansions than this manoeuvres (a start leg that joins a lane
#: straight away needs 1-260 on the shipped plants, most fewer than 200): the search stops there and
#: Hybrid A*'s own plan, which such a request needs to compare cusps anyway, is the plan.
START_LEG_EXPANSIONS = 200
#: An entry is in reach when the stretch of its preferred Reeds-Shepp path that is blocked
#: (``free_ends.blocked_stretch``) is at most this many minimum turning radii long: on the shipped
#: plants' bench poses most start legs past a blocked stretch up to 4 R_min (6.4 m) joined within
#: ``START_LEG_EXPANSIONS`` expansions, most past a longer one did not (docs/planners.md).
REACH_RADII = 4.0
#: Why Hybrid A*'s own plan is taken when no entry is in reach (then the capped search, the rest
#: and that plan were all paid).
NO_FREE_ENTRY = "no lane entry is in reach without manoeuvring (its Reeds-Shepp path is blocked)"
#: Likewise for waypoint's first leg (its preferred Reeds-Shepp path to the first waypoint).
NO_FREE_WAYPOINT = "the first waypoint is not in reach without manoeuvring (its Reeds-Shepp path is blocked)"

#: A driven path is priced by the chords between its poses, a little shorter than its arcs: the
#: Reeds-Shepp length in a bound is scaled by this (a chord of 1/10 of the turning radius is
#: 0.04 % shorter than its arc).
CHORD_FACTOR = 0.995

#: The planner of each request planner with ``START_LEG_EXPANSIONS`` as its iteration limit.
_CAPPED: weakref.WeakKeyDictionary[HybridAStar, HybridAStar] = weakref.WeakKeyDictionary()


@dataclass(slots=True)
class Entry:
    """One way to join the roadmap: the first lane entered at its node ``k0``, the lane entry
    ``pose`` (the start leg's goal), ``bound`` (a lower bound of the whole plan's price: the
    shortest Reeds-Shepp length to ``pose`` plus the price of the rest) and whether the preferred
    Reeds-Shepp path to ``pose`` drives in reverse (``turns``: the vehicle would meet the forward
    lane reversing, a cusp); ``free``: that path is in reach (at most ``REACH_RADII`` turning radii
    of it blocked, ``free_ends.blocked_stretch``).
    ``rest`` (the pieces after the start leg) is planned when needed."""

    k0: int
    pose: Pose
    bound: float
    turns: bool
    free: bool = True
    rest: list[Path] | None = None


@dataclass(frozen=True, slots=True)
class Joined:
    """The plan's pieces between the fixed ends, its price and cusps, and the entry taken."""

    pieces: list[Path]
    cost: float
    cusps: int
    entry: Entry


def joins_at_best_entry(ctx: Context, s: Endpoint, g: Endpoint, roadmap: bool, route_rank: int,
                        replace_by_ha: set) -> bool:
    """True for the requests this module plans: roadmap, from a free start pose to a station,
    on the shortest zone route with no corridor replaced, with fewest manoeuvres on."""
    return (roadmap and not route_rank and not replace_by_ha and s.station is None and g.station is not None
            and ctx.inputs.plant.fewest_manoeuvres)


def joined_plan(ctx: Context, s: Endpoint, g: Endpoint, route: list[RouteNode], detach: Pose, attach: Pose,
                ends: Ends, tried_route: list[str]) -> Plan:
    """The roadmap plan from the free start ``s`` joining the route's first lane at its best entry
    (pieces between the fixed ``ends``), or Hybrid A*'s own plan (alternative
    ``free_ends.FREE_START_TO_GOAL``, pieces the whole path) when the route has no lanes or the
    start leg to every entry turns the vehicle round. Raises LegFailedError (every start leg, or
    a leg of the rest, failed)."""
    forced = forced_cusps(ends)
    straight = preferred_gears(ctx, detach, g.pose)
    plan = route_plan(ctx.inputs.plant, route, set())
    first = plan.steps[0]
    why = ""
    if forced > 0 and straight and all(x < 0 for x in straight):
        why = "the start leg turns round"  # (the vehicle stands to back into the dock)
    elif not isinstance(first, LegStep) or first.goal is None or not plan.slices:
        why = "the zone route has no lanes"
    if why:
        return _hybrid_astar_or_paper(ctx, s, g, route, detach, attach, ends, tried_route, why)
    entries, rest_of = entry_candidates(ctx, route, plan, detach, attach, ends)
    if rest_of is None:
        why = "the start leg turns round" if all(e.turns for e in entries) else NO_FREE_ENTRY
        return _hybrid_astar_or_paper(ctx, s, g, route, detach, attach, ends, tried_route, why)
    best = best_entry(ctx, entries, detach, ends, rest_of)
    if best is None:
        return _hybrid_astar_or_paper(ctx, s, g, route, detach, attach, ends, tried_route,
                                      f"the start leg needs more than {START_LEG_EXPANSIONS} expansions")
    alternative = PLANNED
    if best.entry.k0 > plan.slices[0].k0:
        alternative = f"joins the roadmap at {_steps(ctx, route, plan, best.entry.k0)[0].label.split('>', 1)[1]}"
        ctx.log.notes.append(f"fewest manoeuvres: {alternative} ({best.cusps} cusps, cost {best.cost:.1f} m)")
    return Plan(best.pieces, alternative)


def _hybrid_astar_or_paper(ctx: Context, s: Endpoint, g: Endpoint, route: list[RouteNode], detach: Pose,
                           attach: Pose, ends: Ends, tried_route: list[str], why: str) -> Plan:
    """Hybrid A*'s own plan (``why`` it is the plan in a note); when that search finds nothing,
    the paper's plan of the route (``roadmap.roadmap_middle``), Hybrid A*'s failed search kept in
    the request's memo so that no alternative runs it again."""
    plan = free_start_plan(ctx, s, g, tried_route, why)  # (a failure is kept in the memo)
    return plan if plan is not None else roadmap_middle(ctx, route, detach, attach, set(), ends)


def best_entry(ctx: Context, entries: list[Entry], detach: Pose, ends: Ends, rest_of) -> Joined | None:
    """The cheapest plan over ``entries`` (length + cusp price x cusps), searched in the order of
    their bounds, entries whose start leg turns round last (then those whose Reeds-Shepp path is
    blocked); stops once the best has no more cusps
    than the ends force, no remaining bound is below its price, or ``MAX_JOIN_SEARCHES`` legs
    were searched (``rest_of(entry)``: the pieces after its start leg). None when a start leg
    needed more than ``START_LEG_EXPANSIONS`` expansions before any was found; raises the first
    entry's LegFailedError when every start leg failed."""
    forced = forced_cusps(ends)
    capped = replace(ctx, inputs=replace(ctx.inputs, planner=capped_planner(ctx.inputs.planner)))
    best: Joined | None = None
    failure: LegFailedError | None = None
    searched = 0
    for entry in sorted(entries, key=lambda e: (e.turns, not e.free, e.bound)):
        if best is not None and (best.cusps <= forced or entry.bound >= best.cost - COST_TOL):
            continue  # (a later entry that turns may still have a lower bound)
        if searched >= MAX_JOIN_SEARCHES:
            break
        step, rest = rest_of(entry)
        searched += 1
        try:
            leg = leg_or_fail(capped, detach, entry.pose, 0.0, step.label, 0, step.corridor)
        except LegFailedError as fail:
            if fail.result.reason == ITERATION_LIMIT:
                if best is None:
                    return None
                continue
            failure = failure or fail
            continue
        pieces = [leg, *rest]
        cost, cusps = plan_cost(ctx, pieces, ends)
        if best is None or cost < best.cost - COST_TOL:
            best = Joined(pieces, cost, cusps, entry)
    if best is None:
        assert failure is not None
        raise failure
    return best


def entry_candidates(ctx: Context, route: list[RouteNode], plan: RoutePlan, detach: Pose, attach: Pose,
                     ends: Ends):
    """The entries of the route's first lane (its first node, then up to ``LATER_NODES`` later),
    their bounds from the price of the rest after the first entry (a later entry skips that much
    lane: the same legs and cusps after it), and ``rest_of(entry)``: (its start leg step, the
    pieces after it), planned once (prepared legs); when every entry turns, entries without
    bounds and no ``rest_of``."""
    sl = plan.slices[0]
    lane = sl.chain.poses
    nodes = range(sl.k0, min(sl.k0 + LATER_NODES, sl.k1 - 1) + 1)
    poses = [pose3(lane[sl.bounds[k0]]) for k0 in nodes]
    preferred = [preferred_reeds_shepp(ctx, detach, pose) for pose in poses]
    turns = [rs is None or any(x < 0 for x in rs.lengths) for _, rs in preferred]
    reach = REACH_RADII * ctx.inputs.profile.vehicle.min_turning_radius
    free = [not turn and blocked_stretch(ctx, detach, rs) <= reach
            for turn, (_, rs) in zip(turns, preferred, strict=True)]
    if all(turns) or not any(free):  # (Hybrid A*'s own plan: no rest needed)
        flags = zip(nodes, poses, turns, free, strict=True)
        return [Entry(k0, pose, 0.0, turn, ok) for k0, pose, turn, ok in flags], None
    steps = np.hypot(np.diff(lane[:, 0]), np.diff(lane[:, 1]))
    along = np.concatenate(([0.0], np.cumsum(steps)))
    first_rest, _ = run_steps(ctx, plan.steps[0].goal, plan.steps[1:], attach)
    rest_cost, _ = plan_cost(ctx, first_rest, (None, ends[1]))
    entries = []
    for k0, pose, (shortest, _), turn, ok in zip(nodes, poses, preferred, turns, free, strict=True):
        skipped = float(along[sl.bounds[k0]] - along[sl.bounds[sl.k0]])
        entries.append(Entry(k0, pose, CHORD_FACTOR * shortest + max(rest_cost - skipped, 0.0), turn, ok))
    entries[0].rest = first_rest

    def rest_of(entry: Entry) -> tuple[LegStep, list[Path]]:
        later = _steps(ctx, route, plan, entry.k0)
        if entry.rest is None:
            entry.rest, _ = run_steps(ctx, entry.pose, later[1:], attach)
        head = later[0]
        assert isinstance(head, LegStep)
        return head, entry.rest

    return entries, rest_of


def _steps(ctx: Context, route: list[RouteNode], plan: RoutePlan, k0: int) -> tuple[Step, ...]:
    """The assembly of the route with its first lane entered at node ``k0`` (kept per plant)."""
    sl = plan.slices[0]
    if k0 == sl.k0:
        return plan.steps
    plant = ctx.inputs.plant
    memo = plant.route_chains_memo
    key = ("join", tuple(route), k0)
    steps = memo.get(key)
    if steps is None:
        steps = assembly_steps(plant, [sl.trimmed(k0, sl.k1), *plan.slices[1:]])
        pieces = sum(int(step.piece.poses.nbytes) for step in steps if isinstance(step, PieceStep))
        memo.put(key, steps, ROUTE_PLAN_BYTES + ITEM_BYTES * len(steps) + pieces)
    return steps


@dataclass
class StartLegManoeuvresError(LegFailedError):
    """Waypoint's first leg from a free start pose manoeuvres (it needs more than
    ``START_LEG_EXPANSIONS`` expansions, has a cusp or a reverse start, or its preferred
    Reeds-Shepp path is blocked), or a later waypoint leg of such a request has a cusp: the plan
    would have more cusps than its ends force, so Hybrid A*'s own plan, which that plan would be
    compared with anyway, is the plan at once (``zoned.plan_zoned``), its other legs not searched."""

    why: str = ""


def first_free_leg(ctx: Context, start: Pose, goal: Pose, tol: float, label: str, corridor: str | None,
                   pos_tol: float) -> Path:
    """Waypoint's first leg from the free start pose ``start`` (``legs.leg_or_fail`` with the
    expansions capped); raises ``StartLegManoeuvresError`` when it manoeuvres, or before searching
    when the preferred Reeds-Shepp path to the waypoint is blocked (``NO_FREE_WAYPOINT``),
    LegFailedError when it fails otherwise."""
    if not reeds_shepp_free(ctx, start, preferred_reeds_shepp(ctx, start, goal)[1]):
        raise StartLegManoeuvresError(label, SearchResult(PlanStatus.OK, None, 0, 0.0), 0, corridor, NO_FREE_WAYPOINT)
    capped = replace(ctx, inputs=replace(ctx.inputs, planner=capped_planner(ctx.inputs.planner)))
    try:
        path = leg_or_fail(capped, start, goal, tol, label, 0, corridor, pos_tol)
    except LegFailedError as fail:
        if fail.result.reason != ITERATION_LIMIT:
            raise
        raise StartLegManoeuvresError(label, fail.result, 0, corridor,
                                 f"the start leg needs more than {START_LEG_EXPANSIONS} expansions") from None
    if gear_changes(path.poses, into_lane=False):
        raise StartLegManoeuvresError(label, SearchResult(PlanStatus.OK, None, 0, 0.0), 0, corridor,
                                 "the start leg manoeuvres")
    return path


def capped_planner(planner: HybridAStar) -> HybridAStar:
    """``planner`` with ``START_LEG_EXPANSIONS`` as its iteration limit (built once per planner):
    a search it completes is the one ``planner`` runs (same kernel, same path)."""
    capped = _CAPPED.get(planner)
    if capped is None:
        capped = _CAPPED[planner] = HybridAStar(planner.checker, replace(planner.params,
                                                                          max_iterations=START_LEG_EXPANSIONS))
    return capped
