"""A free goal pose joined from the roadmap (issue 23 items 2 and 4, docs/planners.md, A free start
or goal): arriving at it reversing after the forward lanes is the one cusp it forces, so that cusp
alone costs no second, whole-distance Hybrid A* search; a leg to it whose forward search stalls
searches reversed with an eighth of the stall budget, and when that stalls too gives way to Hybrid
A*'s own plan from the start (the path hybrid_astar returns for the same request) instead of
searching on from the lane end."""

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
# maps/hard_goals.json, default plant: from station 22 to lane C4's wall, reached reversing from lane
# C4 (its leg from the lane does not stall)
REVERSE_STATION, REVERSE_GOAL = "22", (69.441, 26.75, -1.571)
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
    result = plan_route(plant, route_request(REVERSE_STATION, REVERSE_GOAL, "roadmap"), leg_cache=cache)
    assert result.ok, result.error
    assert result.alternative == PLANNED
    poses = result.path.poses
    assert count_cusps(poses) == 1 and poses[-2, 3] < 0  # forward lanes, then the one reverse arrival
    start = plant.station(REVERSE_STATION).pose
    whole = [key for key in cache.legs if key.start == start and key.goal == REVERSE_GOAL]
    assert whole == []  # Hybrid A* from the start to the goal pose was not searched
    assert _problems(plant, result, start, REVERSE_GOAL) == []
    ha = plan_route(plant, route_request(REVERSE_STATION, REVERSE_GOAL, "hybrid_astar"))
    assert count_cusps(poses) <= count_cusps(ha.path.poses)


def test_a_leg_that_stalls_gives_way_to_hybrid_astars_plan(warehouse) -> None:
    """Lane M's end to the goal 2 cm off its wall: forward and bounded reversed searches stall."""
    on, start, goal = warehouse, WAREHOUSE_STATION, WAREHOUSE_GOAL
    result = plan_route(on, route_request(start, goal, "roadmap"))
    assert result.ok, result.error
    ha = plan_route(on, route_request(start, goal, "hybrid_astar"))
    assert any("stalled" in note for note in result.notes), result.notes
    assert result.alternative == FREE_START_TO_GOAL
    assert result.path.poses.tobytes() == ha.path.poses.tobytes()  # hybrid_astar's own path
    assert all(leg.status is PlanStatus.OK for leg in result.legs)
    assert [leg.label for leg in result.legs] == ["start>goal (free)"]
    assert _problems(on, result, on.station(start).pose, goal) == []


@pytest.mark.parametrize(("which", "algorithm"), [("warehouse", "waypoint"), ("default", "roadmap"),
                                                  ("default", "waypoint")])
def test_a_leg_whose_bounded_reversed_search_arrives_keeps_the_roadmap(plant, warehouse, which, algorithm) -> None:
    """The leg to the free goal stalls forward, and its reversed search (an eighth of the stall
    budget) reaches it: the leg is kept (no give-way, no 'stalled' note) and the plan has no more
    cusps than Hybrid A*'s own (the fewest-manoeuvres rule may still pick that one)."""
    on, start, goal = (warehouse, WAREHOUSE_STATION, WAREHOUSE_GOAL) if which == "warehouse" else (
        plant, ISSUE_START, ISSUE_GOAL)
    result = plan_route(on, route_request(start, goal, algorithm))
    assert result.ok, result.error
    assert not any("stalled" in note for note in result.notes), result.notes
    assert all(leg.status is PlanStatus.OK for leg in result.legs)
    ha = plan_route(on, route_request(start, goal, "hybrid_astar"))
    assert count_cusps(result.path.poses) <= count_cusps(ha.path.poses)
    if which == "warehouse":  # waypoint through lane M: 3 cusps against hybrid_astar's 7
        assert result.alternative == PLANNED and result.legs[-1].label.endswith(">attachment")
        assert count_cusps(result.path.poses) < count_cusps(ha.path.poses)
    start = on.station(start).pose if isinstance(start, str) else start
    assert _problems(on, result, start, goal) == []

