"""A free goal pose joined from the roadmap (issue 23 items 2 and 4, docs/planners.md, A free start
or goal): arriving at it reversing after the forward lanes is the one cusp it forces, so that cusp
alone costs no second, whole-distance Hybrid A* search; a leg to it whose stall fallback stalls
too gives way to Hybrid A*'s own plan from the start (the path hybrid_astar returns for the same
request) instead of searching on to the iteration limit."""

from __future__ import annotations

import pytest
from support.goal_path_checks import path_problems
from support.service import default_backend

from corridor.core.path import count_cusps
from corridor.core.planners import plan_route, route_request
from corridor.core.planners.free_ends import FREE_START_TO_GOAL
from corridor.core.planners.results import PLANNED
from corridor.core.plant import load_plant, shipped_plant_path
from corridor.core.search import PlanStatus

ISSUE_START = (8.53, 34.38, 1.79)
ISSUE_GOAL = (56.03, 38.53, 3.125)  # corridor C4, 3 cm off its wall, facing against the lane
# maps/hard_goals.json, warehouse plant: from station 21 to lane M, 2 cm off its wall; the leg from
# lane M's end stalls forward and reversed
WAREHOUSE_STATION, WAREHOUSE_GOAL = "21", (40.45, 16.8, 1.571)


class RecordingLegCache:
    """A leg cache (``results.LegCache``) that keeps every leg searched and found."""

    def __init__(self) -> None:
        self.legs: dict = {}

    def get(self, key):
        return self.legs.get(key)

    def put(self, key, value) -> None:
        self.legs[key] = value


@pytest.fixture(scope="module")
def plant():
    return default_backend().plant


@pytest.fixture(scope="module")
def warehouse():
    return load_plant(shipped_plant_path("warehouse"))


def _problems(plant, result, start, goal) -> list[str]:
    prof = plant.profile()
    return path_problems(result.path.poses, plant.grid, prof.checker.polygon, prof.vehicle.min_turning_radius,
                         start, goal)


def test_a_reverse_arrival_at_a_free_goal_runs_no_whole_distance_search(plant) -> None:
    cache = RecordingLegCache()
    result = plan_route(plant, route_request(ISSUE_START, ISSUE_GOAL, "roadmap"), leg_cache=cache)
    assert result.ok, result.error
    assert result.alternative == PLANNED
    poses = result.path.poses
    assert count_cusps(poses) == 1 and poses[-2, 3] < 0  # forward lanes, then the one reverse arrival
    whole = [key for key in cache.legs if key.start == ISSUE_START and key.goal == ISSUE_GOAL]
    assert whole == []  # Hybrid A* from the start to the goal pose was not searched
    assert _problems(plant, result, ISSUE_START, ISSUE_GOAL) == []
    ha = plan_route(plant, route_request(ISSUE_START, ISSUE_GOAL, "hybrid_astar"))
    assert count_cusps(poses) <= count_cusps(ha.path.poses)


@pytest.mark.parametrize("algorithm", ["roadmap", "waypoint"])
def test_a_leg_that_stalls_twice_gives_way_to_hybrid_astars_plan(warehouse, algorithm) -> None:
    request = route_request(WAREHOUSE_STATION, WAREHOUSE_GOAL, algorithm)
    result = plan_route(warehouse, request)
    assert result.ok, result.error
    ha = plan_route(warehouse, route_request(WAREHOUSE_STATION, WAREHOUSE_GOAL, "hybrid_astar"))
    if algorithm == "roadmap":  # (waypoint's goal leg starts elsewhere in the lane and need not stall)
        assert any("stalled" in note for note in result.notes), result.notes
    if any("stalled" in note for note in result.notes):
        assert result.alternative == FREE_START_TO_GOAL
        assert result.path.poses.tobytes() == ha.path.poses.tobytes()  # hybrid_astar's own path
    assert all(leg.status is PlanStatus.OK for leg in result.legs)
    start = warehouse.station(WAREHOUSE_STATION).pose
    assert _problems(warehouse, result, start, WAREHOUSE_GOAL) == []

