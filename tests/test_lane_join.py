"""Joining the roadmap from a free start pose at the best lane entry (issue 23 item 2,
``core/planners/join.py``, docs/planners.md *Joining the roadmap from a free start*): the bound of
every entry is a true lower bound of its plan's price, the entry chosen is the cheapest (or its
plan has only the cusps its ends force), a route without lanes is Hybrid A*'s own path, a capped
start leg is the uncapped search's leg, and station pairs never take the join."""

from __future__ import annotations

import time

import pytest

from corridor.core.planners import plan_route, route_request
from corridor.core.planners.context import Context, PlanLog, RouteInputs
from corridor.core.planners.endpoints import find_entry_path, resolve_endpoint
from corridor.core.planners.fewest import COST_TOL, forced_cusps, plan_cost
from corridor.core.planners.free_ends import FREE_START_TO_GOAL, free_start_plan
from corridor.core.planners.join import (
    NO_FREE_ENTRY,
    best_entry,
    capped_planner,
    entry_candidates,
    joined_plan,
)
from corridor.core.planners.legs import LegFailedError, run_leg
from corridor.core.planners.roadmap import route_plan
from corridor.core.planners.route_nodes import zone_sequence
from corridor.core.plant import default_plant_path, load_plant, shipped_plant_path
from corridor.tools.bench_pose_station import pose_station_requests

REQUESTS = 24
#: The notes of a plan that is Hybrid A*'s own because a start leg (or a later waypoint leg) manoeuvres.
MANOEUVRES = ("expansions", "the start leg manoeuvres", "without manoeuvring", "' manoeuvres")


@pytest.fixture(scope="module", params=["default", "warehouse"])
def plant(request):
    path = default_plant_path() if request.param == "default" else shipped_plant_path("warehouse")
    p = load_plant(path)
    p.prepare()
    return p


def _context(plant, start, goal, deadline=None) -> Context:
    """The context ``plan_route`` builds for a request without obstacles."""
    prof = plant.profile()
    inputs = RouteInputs(plant, prof, prof.checker, prof.planner, "", deadline, None, use_prepared=True,
                         checked=frozenset((start, goal)), fixed_free=True)
    return Context(inputs, PlanLog(), {})


def _joins(plant):
    """(ctx, start, goal endpoint, route, attach, ends) of the requests whose route has lanes."""
    out = []
    for _, start, goal in pose_station_requests(plant, REQUESTS, 23):
        req = route_request(start, goal)
        s, g = resolve_endpoint(plant, req.start, "start"), resolve_endpoint(plant, req.goal, "goal")
        ctx = _context(plant, s.pose, g.pose)
        entry_path, attach = find_entry_path(ctx, g)
        route = plant.route(plant.area_of(*s.pose[:2]), g.station.goal_area)
        if route is None or not route_plan(plant, route, set()).slices:
            continue
        out.append((ctx, s, g, route, attach, (None, entry_path)))
    assert len(out) >= REQUESTS // 3
    return out


def test_every_bound_is_a_lower_bound_and_the_entry_chosen_is_the_cheapest(plant) -> None:
    checked = 0
    for ctx, s, _g, route, attach, ends in _joins(plant):
        plan = route_plan(plant, route, set())
        entries, rest_of = entry_candidates(ctx, route, plan, s.pose, attach, ends)
        if rest_of is None:
            assert all(e.turns or not e.free for e in entries)
            continue  # (every start leg turns round: Hybrid A*'s own plan)
        prices = []
        for entry in entries:
            step, rest = rest_of(entry)
            try:  # uncapped: the leg the plan would have
                leg = run_leg(ctx, s.pose, entry.pose, 0.0, step.label, 0)
            except LegFailedError:
                continue
            cost, cusps = plan_cost(ctx, [leg, *rest], ends)
            assert entry.bound <= cost + COST_TOL, (s.pose, entry.k0, entry.bound, cost)
            prices.append((cost, cusps, entry.k0))
        if not prices:
            continue  # (no start leg found: the plan fails, or re-routes)
        chosen = best_entry(ctx, entries, s.pose, ends, rest_of)
        if chosen is None:
            continue  # (a start leg beyond the expansion cap: Hybrid A*'s own plan)
        checked += 1
        cheapest = min(prices)
        if chosen.cusps > forced_cusps(ends):  # (a plan with only its forced cusps ends the search)
            assert chosen.cost <= cheapest[0] + COST_TOL, (s.pose, chosen.entry.k0, prices)
        assert chosen.cusps >= forced_cusps(ends)
    assert checked >= 4


def test_a_route_without_lanes_is_hybrid_astars_own_path(plant) -> None:
    found = 0
    for _, start, goal in pose_station_requests(plant, 40, 24):
        req = route_request(start, goal)
        s, g = resolve_endpoint(plant, req.start, "start"), resolve_endpoint(plant, req.goal, "goal")
        if plant.area_of(*s.pose[:2]) != g.station.goal_area:
            continue
        roadmap = plan_route(plant, route_request(start, goal, "roadmap"))
        ha = plan_route(plant, route_request(start, goal, "hybrid_astar"))
        if not ha.ok:
            continue
        found += 1
        assert roadmap.ok and roadmap.alternative == FREE_START_TO_GOAL, roadmap.notes
        assert (roadmap.path.poses == ha.path.poses).all()
    assert found >= 2


def test_a_capped_start_leg_is_the_uncapped_search(plant) -> None:
    prof = plant.profile()
    capped = capped_planner(prof.planner)
    assert capped is capped_planner(prof.planner)  # built once
    same = 0
    for _ctx, s, _g, route, _attach, _ends in _joins(plant)[:8]:
        goal = route_plan(plant, route, set()).steps[0].goal
        full = prof.planner.plan(s.pose, goal, heuristic=prof.field(goal))
        short = capped.plan(s.pose, goal, heuristic=prof.field(goal))
        if short.ok:
            same += 1
            assert full.ok and (short.path.poses == full.path.poses).all()
        elif short.reason == "iteration_limit":
            assert not full.ok or full.expansions > capped.params.max_iterations
        else:  # (unreachable: the same outcome)
            assert not full.ok and full.reason == short.reason
    assert same >= 2


def test_station_pairs_never_take_the_join(plant) -> None:
    ids = list(plant.stations)[:6]
    for a, b in zip(ids, ids[1:], strict=False):
        for algorithm in ("roadmap", "waypoint"):
            r = plan_route(plant, route_request(a, b, algorithm))
            assert r.ok, r.error
            assert "joins the roadmap" not in r.alternative
            assert r.alternative != FREE_START_TO_GOAL
            assert not any("joins the roadmap" in note or "expansions" in note for note in r.notes)


def test_the_joined_plan_joins_at_one_of_the_entries(plant) -> None:
    for ctx, s, g, route, attach, ends in _joins(plant)[:10]:
        try:
            plan = joined_plan(ctx, s, g, route, s.pose, attach, ends, zone_sequence(route))
        except LegFailedError:
            continue  # (no path from this pose: hybrid_astar finds none either, tests/test_fleet_shaped.py)
        if plan.alternative == FREE_START_TO_GOAL:
            assert [p.parts[0].label for p in plan.pieces] == ["start>goal (free)"]
            continue
        entries, _ = entry_candidates(ctx, route, route_plan(plant, route, set()), s.pose, attach, ends)
        joined_at = tuple(float(v) for v in plan.pieces[0].poses[-1, :3])
        assert any(max(abs(a - b) for a, b in zip(joined_at, e.pose, strict=True)) < 1e-6 for e in entries)


@pytest.mark.parametrize("algorithm", ["roadmap", "waypoint"])
def test_a_start_leg_that_manoeuvres_gives_hybrid_astars_own_path(plant, algorithm) -> None:
    taken = 0
    for _, start, goal in pose_station_requests(plant, REQUESTS, 23):
        r = plan_route(plant, route_request(start, goal, algorithm))
        if not r.ok or not any(why in n for n in r.notes for why in MANOEUVRES):
            continue
        taken += 1
        ha = plan_route(plant, route_request(start, goal, "hybrid_astar"))
        assert r.alternative == FREE_START_TO_GOAL and [leg.label for leg in r.legs] == ["start>goal (free)"]
        assert ha.ok and (r.path.poses == ha.path.poses).all()
    assert taken >= 1


def test_no_entry_in_reach_takes_hybrid_astars_plan_before_any_start_leg_is_searched(plant) -> None:
    """When no entry's preferred Reeds-Shepp path is free (``NO_FREE_ENTRY``), the one search is
    Hybrid A*'s own plan: no capped start leg and no rest are searched first."""
    taken = 0
    for ctx, s, g, route, attach, ends in _joins(plant):
        entries, rest_of = entry_candidates(ctx, route, route_plan(plant, route, set()), s.pose, attach, ends)
        if rest_of is not None or all(e.turns for e in entries):
            assert rest_of is None or any(e.free for e in entries)
            continue
        assert not any(e.free for e in entries)
        try:
            plan = joined_plan(ctx, s, g, route, s.pose, attach, ends, zone_sequence(route))
        except LegFailedError:
            continue
        taken += 1
        assert plan.alternative == FREE_START_TO_GOAL
        assert [rec.label for rec in ctx.log.legs] == ["start>goal (free)"]
        assert any(NO_FREE_ENTRY in n for n in ctx.log.notes)
    assert taken >= 1


def test_a_failed_hybrid_astar_plan_is_not_searched_again(plant) -> None:
    _, start, goal = pose_station_requests(plant, 1, 23)[0]
    req = route_request(start, goal)
    s, g = resolve_endpoint(plant, req.start, "start"), resolve_endpoint(plant, req.goal, "goal")
    ctx = _context(plant, s.pose, g.pose, deadline=time.perf_counter() - 1.0)  # already late: the search fails
    assert free_start_plan(ctx, s, g, []) is None
    with pytest.raises(LegFailedError):
        run_leg(ctx, s.pose, g.pose, 0.0, "start>goal (free)", 0)
    assert [(rec.label, rec.cached) for rec in ctx.log.legs] == [("start>goal (free)", False),
                                                                  ("start>goal (free)", True)]
