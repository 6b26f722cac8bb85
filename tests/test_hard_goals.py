"""Hard goals (issue 23 item 4): a goal pressed against a corridor wall with its heading against
the lane is found by every algorithm (a stalled forward search falls back to a reversed one), the
path checked independently (tests/support/goal_path_checks.py); a goal walled off in a pocket is
``no_path`` with reason ``unreachable`` without a search; every failure names its leg and reason,
in the core error and on the wire; the bench's hard goals are proven reachable."""

from __future__ import annotations

import math
from dataclasses import replace
from typing import get_args

import msgspec
import numpy as np
import pytest
from support.goal_path_checks import path_problems
from support.service import default_backend

from corridor.core.errors import NO_PATH_REASONS
from corridor.core.planners import plan_route, route_request
from corridor.core.search import HybridAStar, PlanStatus
from corridor.schemas.wire import ErrorInfo, NoPathReason, PlanReply
from corridor.service.replies import reply_from_route
from corridor.tools.hard_goals import HARD_GOALS_FILE, PLANTS, load_hard_goals

ISSUE_START = (8.53, 34.38, 1.79)
ISSUE_GOAL = (56.03, 38.53, 3.125)  # corridor C4, 3 cm off its wall, facing against the lane
# a 4 m box of 0.3 m walls in machine area A1 around a free goal: nothing reaches it
POCKET_GOAL = (12.0, 14.0, 0.0)
POCKET = [{"type": "polygon", "points": pts} for pts in (
    [[9.7, 11.7], [14.3, 11.7], [14.3, 12.0], [9.7, 12.0]], [[9.7, 16.0], [14.3, 16.0], [14.3, 16.3], [9.7, 16.3]],
    [[9.7, 12.0], [10.0, 12.0], [10.0, 16.0], [9.7, 16.0]], [[14.0, 12.0], [14.3, 12.0], [14.3, 16.0], [14.0, 16.0]],
)]


@pytest.fixture(scope="module")
def plant():
    return default_backend().plant


def _problems(plant, poses, start=None, goal=None) -> list[str]:
    prof = plant.profile()
    # the forklift of maps/default_plant.yaml: 1.8 m x 1.0 m, rear overhang 0.4 m (written out here)
    polygon = np.array([[-0.4, -0.5], [1.4, -0.5], [1.4, 0.5], [-0.4, 0.5]])
    return path_problems(poses, plant.grid, polygon, prof.vehicle.min_turning_radius, start, goal)


@pytest.mark.parametrize("algorithm", ["hybrid_astar", "roadmap", "waypoint"])
def test_the_issue_query_is_solved_with_a_valid_path(plant, algorithm) -> None:
    result = plan_route(plant, route_request(ISSUE_START, ISSUE_GOAL, algorithm))
    assert result.ok, result.error
    poses = result.path.poses
    assert _problems(plant, poses, ISSUE_START, ISSUE_GOAL) == []
    assert abs(math.remainder(poses[-1, 2] - ISSUE_GOAL[2], math.tau)) < 1e-6
    assert len(result.checker.path_collisions(poses)) == 0


def test_a_stalled_search_is_found_reversed_and_driven_forward(plant) -> None:
    prof = plant.profile()
    planner = HybridAStar(prof.checker, replace(prof.planner.params, max_planning_time=30.0))
    found = planner.plan(ISSUE_START, ISSUE_GOAL)
    assert found.status is PlanStatus.OK and "reversed search" in found.message
    assert found.swept_clear and _problems(plant, found.path.poses, ISSUE_START, ISSUE_GOAL) == []
    motions, analytic_from = found.motions
    assert analytic_from is None
    assert sum(m.length for m in motions) == pytest.approx(
        float(np.sum(np.hypot(*np.diff(found.path.poses[:, :2], axis=0).T))), rel=0.02)
    gears = [m.gear for m in motions if m.length > 1e-9]
    assert gears[-1] == found.path.poses[-2, 3]  # the last motion reverses into the corridor, as the poses say
    # without the stall fallback the same search floods A5 until its iteration limit
    plain = HybridAStar(prof.checker, replace(prof.planner.params, stall_expansions=0, max_iterations=20_000))
    flooded = plain.plan(ISSUE_START, ISSUE_GOAL)
    assert flooded.status is PlanStatus.NO_PATH and flooded.reason == "iteration_limit"
    assert "iteration limit 20000" in flooded.message


def test_searches_that_do_not_stall_keep_their_paths(plant) -> None:
    prof = plant.profile()
    plain = HybridAStar(prof.checker, replace(prof.planner.params, stall_expansions=0))
    ids = sorted(plant.stations)
    for a, b in zip(ids, ids[3:] + ids[:3], strict=True):
        start, goal = plant.station(a).pose, plant.station(b).pose
        ours, before = prof.planner.plan(start, goal), plain.plan(start, goal)
        assert ours.expansions == before.expansions
        assert np.array_equal(ours.path.poses, before.path.poses)


def test_a_walled_off_goal_is_unreachable_at_once(plant) -> None:
    for algorithm in ("hybrid_astar", "roadmap", "waypoint"):
        result = plan_route(plant, route_request(ISSUE_START, POCKET_GOAL, algorithm, obstacles=POCKET))
        assert result.status is PlanStatus.NO_PATH
        assert result.error.reason == "unreachable", (algorithm, result.error)
        failed = [leg for leg in result.legs if leg.status is not PlanStatus.OK]
        assert failed and failed[-1].expansions == 0  # proven by the 2D field, no search
        assert failed[-1].label in str(result.error) and "(unreachable)" in str(result.error)
        reply = reply_from_route(result, plant)
        assert (reply.error.code, reply.error.reason) == ("no_path", "unreachable")
        assert failed[-1].label in reply.error.message


def test_every_failure_reason_reaches_the_wire(plant) -> None:
    prof = plant.profile()
    budget = HybridAStar(prof.checker, replace(prof.planner.params, stall_expansions=0, max_iterations=50))
    assert budget.plan(ISSUE_START, ISSUE_GOAL).reason == "iteration_limit"
    late = plan_route(plant, route_request(ISSUE_START, ISSUE_GOAL, "hybrid_astar", deadline=0.0))
    assert late.status is PlanStatus.TIMEOUT and late.error.reason == "deadline"
    assert reply_from_route(late, plant).error.reason == "deadline"
    assert set(get_args(NoPathReason)) == set(NO_PATH_REASONS)
    # an old reply without ``reason`` still decodes, and a new one round-trips
    old = msgspec.json.decode(b'{"code": "no_path", "message": "m"}', type=ErrorInfo)
    assert old.reason is None
    new = PlanReply(status="error", error=ErrorInfo(code="no_path", message="m", reason="unreachable"))
    assert msgspec.json.decode(msgspec.json.encode(new), type=PlanReply).error.reason == "unreachable"


def test_the_hard_goal_file_holds_free_goals_on_both_plants() -> None:
    from corridor.core.plant import load_plant, shipped_plant_path

    goals = load_hard_goals(HARD_GOALS_FILE)
    assert set(goals) == set(PLANTS)
    for name, queries in goals.items():
        checker = load_plant(shipped_plant_path(name)).profile().checker
        kinds = {q["kind"] for q in queries}
        assert {"lane_wall", "station_front", "area_wall"} <= kinds
        for q in queries:
            assert checker.pose_free(*q["goal"]), (name, q)
            # pressed against a wall: within 10 cm of touching one
            x, y, th = q["goal"]
            assert any(not checker.pose_free(x - math.sin(th) * side * 0.1, y + math.cos(th) * side * 0.1, th)
                       for side in (1, -1)), (name, q)


def test_a_search_next_to_its_goal_stalls_sooner(plant) -> None:
    """The issue's forward search comes within a turning radius of its goal and floods there: it
    stalls after a quarter of ``stall_expansions`` without progress (it took 4,518 expansions when
    the whole budget applied); a bounded search then searches reversed with an eighth of the budget
    (here that stalls too: the search ends ``stalled``), the goal kept as tight for the request's
    next search, which starts reversed with the whole budget."""
    from corridor.core.search.kernel import NEAR_GOAL_STALL_SHARE

    prof = plant.profile()
    planner = prof.planner
    tight: set = set()
    bounded = planner.plan(ISSUE_START, ISSUE_GOAL, tight_goals=tight, exhaustive=False)
    assert bounded.status is PlanStatus.NO_PATH and bounded.reason == "stalled"
    stall = planner.params.stall_expansions
    assert stall // NEAR_GOAL_STALL_SHARE < bounded.expansions < stall
    assert tight == {ISSUE_GOAL}
    again = planner.plan(ISSUE_START, ISSUE_GOAL, tight_goals=tight)
    assert again.ok and "reversed search" in again.message
    assert _problems(plant, again.path.poses, ISSUE_START, ISSUE_GOAL) == []
    whole = planner.plan(ISSUE_START, ISSUE_GOAL)  # forward, stalled, then the same reversed search
    assert whole.path.poses.tobytes() == again.path.poses.tobytes()
    forward = whole.expansions - again.expansions
    assert stall // NEAR_GOAL_STALL_SHARE < forward < bounded.expansions  # the bounded one searched reversed too


@pytest.mark.service  # (render_hard's machine description runs a child process)
def test_the_hard_bench_names_each_rows_slowest_plans_with_their_kernel_runs() -> None:
    from corridor.tools.bench_hard import render_hard, run_hard_plant

    queries = load_hard_goals()["default"][:2]  # issue 23's query (stalls, then reversed) and a lane wall
    rows = run_hard_plant("default", queries, algorithms=("hybrid_astar",))
    (row,) = rows
    assert (row["solved"], row["invalid"], row["failures"]) == (2, 0, [])
    assert len(row["slowest"]) == 2 and all(any(f"-> {q['goal']}:" in t for t in row["slowest"]) for q in queries)
    issue = next(t for t in row["slowest"] if f"-> {queries[0]['goal']}:" in t)
    assert "start>goal" in issue and "kernel runs: F " in issue and " stalled " in issue and ", R " in issue
    text = render_hard(rows, None)
    assert "Slowest 3 plans per row" in text and all(f"- default hybrid_astar: {t}" in text for t in row["slowest"])
