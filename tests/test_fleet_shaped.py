"""Fleet-shaped requests (issue 23, item 2): free poses in machine areas, lanes and junctions to
stations on both shipped plants. Every path passes the independent checks of
``support.path_checks``; roadmap and waypoint have more cusps than hybrid_astar on at most 2 %
of the requests; a free start never re-plans its leg for other lane entries or zone routes.
(Speed is measured by ``corridor bench service --requests pose-station``, not here.)"""

from __future__ import annotations

import pytest
from support.path_checks import path_problems

from corridor.core.path import count_cusps
from corridor.core.planners import plan_route, route_request
from corridor.core.planners.alternatives import FREE_DOCK_TO_DOCK
from corridor.core.planners.free_ends import FREE_START_TO_GOAL
from corridor.core.planners.lanes import FREE_NO_LANES
from corridor.core.plant import default_plant_path, load_plant, shipped_plant_path
from corridor.tools.bench_pose_station import pose_station_requests

#: Requests per plant, and the share of them allowed more cusps than hybrid_astar's.
REQUESTS, MORE_CUSPS_SHARE = 50, 0.02


@pytest.fixture(scope="module", params=["default", "warehouse"])
def plant(request):
    path = default_plant_path() if request.param == "default" else shipped_plant_path("warehouse")
    p = load_plant(path)
    p.prepare()
    return p


@pytest.fixture(scope="module")
def plans(plant):
    """(kind, start, goal, {algorithm: RouteResult}) of every request."""
    out = []
    for kind, start, goal in pose_station_requests(plant, REQUESTS, 23):
        results = {a: plan_route(plant, route_request(start, goal, a)) for a in ("roadmap", "waypoint", "hybrid_astar")}
        out.append((kind, tuple(start), str(goal), results))
    return out


def test_the_requests_cover_machine_areas_lanes_and_junctions(plant, plans) -> None:
    kinds = {kind for kind, *_ in plans}
    assert {"machine area", "lane"} <= kinds
    assert len(plans) == REQUESTS
    if plant.name == "warehouse":
        assert "junction" in kinds


@pytest.mark.parametrize("algorithm", ["roadmap", "waypoint", "hybrid_astar"])
def test_every_path_is_valid(plant, plans, algorithm) -> None:
    prof = plant.profile()
    failed = 0
    for _, start, goal, results in plans:
        r = results[algorithm]
        if not r.ok:
            failed += 1
            assert not results["hybrid_astar"].ok or algorithm == "hybrid_astar", (start, goal, r.error)
            continue
        station = plant.station(goal)
        problems = path_problems(r.path.poses, start, station.pose, plant.grid, prof.vehicle, prof.params.path_spacing)
        assert problems == [], (algorithm, start, goal, problems)
    # some random poses (across a narrow lane, at a junction) no algorithm leaves yet: issue 23's hard
    # goals (item 4); roadmap and waypoint fail only where hybrid_astar fails too (above)
    assert failed <= 0.2 * len(plans)


@pytest.mark.parametrize("algorithm", ["roadmap", "waypoint"])
def test_no_more_cusps_than_hybrid_astar_beyond_2_percent(plans, algorithm) -> None:
    both = [res for *_, res in plans if res[algorithm].ok and res["hybrid_astar"].ok]
    pairs = [(_cusps(r[algorithm]), _cusps(r["hybrid_astar"])) for r in both]
    more = [(a, b) for a, b in pairs if a > b]
    assert len(more) <= MORE_CUSPS_SHARE * len(both), more


def test_a_free_start_never_replans_its_leg_for_other_entries_or_routes(plans) -> None:
    for _, start, goal, results in plans:
        for algorithm in ("roadmap", "waypoint"):
            r = results[algorithm]
            if not r.ok:
                continue
            assert r.alternative not in (FREE_NO_LANES, FREE_DOCK_TO_DOCK), (start, goal, r.alternative)
            assert "next shortest zone route" not in r.alternative
            assert not r.alternative.startswith("without waypoint")
            searched = [leg.label for leg in r.legs]
            if r.alternative == FREE_START_TO_GOAL:
                assert searched == ["start>goal (free)"]


def _cusps(result) -> int:
    return count_cusps(result.path.poses)
