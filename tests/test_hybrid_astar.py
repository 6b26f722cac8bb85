"""Hybrid A* on generated maps: every returned path is valid; unreachable goals say so."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from corridor.core.collision import CollisionChecker
from corridor.core.errors import InputError
from corridor.core.grid_map import GridMap
from corridor.core.path import curvatures, path_metrics, step_lengths, validate_path
from corridor.core.search import PARAMETERS, HybridAStar, KernelParams, PlanStatus, SearchParams, SearchWorkspace
from corridor.core.vehicle import Vehicle
from corridor.tools.generated_maps import clutter_grid, maze_cell_centre, maze_grid

VEHICLE = Vehicle.rectangle(0.8, 0.5, 0.2, 0.8)
PARAMS = SearchParams(max_planning_time=3.0, path_spacing=0.05)


def _free_pose(checker: CollisionChecker, rng: np.random.Generator) -> tuple[float, float, float]:
    g = checker.grid
    for _ in range(500):
        pose = (rng.uniform(0.5, g.width_m - 0.5), rng.uniform(0.5, g.height_m - 0.5), rng.uniform(-math.pi, math.pi))
        if checker.pose_free(*pose):
            return pose
    raise AssertionError("no free pose found")


def assert_valid(result, checker: CollisionChecker, start, goal, params: SearchParams) -> None:
    poses = result.path.poses
    assert np.allclose(poses[0, :3], start, atol=1e-9)
    assert math.hypot(poses[-1, 0] - goal[0], poses[-1, 1] - goal[1]) <= max(params.tolerance, 1e-6)
    assert step_lengths(poses).max() <= params.path_spacing * (1 + 1e-9)
    assert curvatures(poses).max() <= checker.vehicle.max_curvature * 1.01
    assert checker.path_free(poses)
    assert validate_path(result.path, checker, params.path_spacing) == []


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 100_000))
def test_paths_on_cluttered_maps_are_valid(seed: int) -> None:
    rng = np.random.default_rng(seed)
    grid = clutter_grid(14.0, 10.0, 0.05, n_boxes=int(rng.integers(3, 12)), box_m=(0.3, 1.5), seed=seed)
    checker = CollisionChecker(grid, VEHICLE)
    planner = HybridAStar(checker, PARAMS)
    start, goal = _free_pose(checker, rng), _free_pose(checker, rng)
    result = planner.plan(start, goal)
    assert result.status in (PlanStatus.OK, PlanStatus.NO_PATH, PlanStatus.TIMEOUT)
    if result.ok:
        assert_valid(result, checker, start, goal, PARAMS)
    else:
        assert result.path is None and result.message


# A perfect maze (a spanning tree of cells, plus extra openings) joins every cell to every other:
# any two cell centres, at any heading, are connected, so the planner must find a path.
MAZE_CELLS = (9, 6)  # cells of maze_grid(28, 19) with 2.5 m corridors and 0.5 m walls
CONNECTED_PARAMS = SearchParams(max_planning_time=20.0, path_spacing=0.05)
HEADINGS = st.sampled_from([0.0, math.pi / 2, -math.pi, -math.pi / 2, math.pi / 4, -3 * math.pi / 4])  # in [-pi, pi)


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=st.integers(0, 100_000),
    start_cell=st.tuples(st.integers(0, MAZE_CELLS[0] - 1), st.integers(0, MAZE_CELLS[1] - 1)),
    goal_cell=st.tuples(st.integers(0, MAZE_CELLS[0] - 1), st.integers(0, MAZE_CELLS[1] - 1)),
    start_heading=HEADINGS,
    goal_heading=HEADINGS,
)
def test_connected_poses_in_a_maze_are_always_found(seed, start_cell, goal_cell, start_heading, goal_heading) -> None:
    grid = maze_grid(28.0, 19.0, corridor_m=2.5, seed=seed)
    checker = CollisionChecker(grid, VEHICLE)
    start = (*maze_cell_centre(*start_cell), start_heading)
    goal = (*maze_cell_centre(*goal_cell), goal_heading)
    assert checker.pose_free(*start) and checker.pose_free(*goal)
    result = HybridAStar(checker, CONNECTED_PARAMS).plan(start, goal)
    assert result.ok, f"{result.status}: {result.message}"
    assert_valid(result, checker, start, goal, CONNECTED_PARAMS)


def test_maze_paths_are_valid_and_reuse_the_goal_field() -> None:
    grid = maze_grid(30.0, 21.0, corridor_m=2.5, seed=4)
    checker = CollisionChecker(grid, VEHICLE)
    planner = HybridAStar(checker, PARAMS)
    goal = (*maze_cell_centre(8, 5), math.pi / 2)
    field = planner.heuristic_field(goal)
    found = 0
    for i, j in ((0, 0), (3, 5), (7, 0), (1, 4)):
        start = (*maze_cell_centre(i, j), 0.0)
        result = planner.plan(start, goal, heuristic=field)
        assert result.ok, result.message
        assert_valid(result, checker, start, goal, PARAMS)
        found += 1
        metrics = path_metrics(result.path.poses, checker)
        assert metrics.length >= math.hypot(goal[0] - start[0], goal[1] - start[1])
        assert metrics.min_clearance >= 0.0
    assert found == 4


def _walled(open_gap: bool) -> GridMap:
    occ = np.zeros((100, 200), dtype=np.uint8)
    occ[[0, -1], :] = 1
    occ[:, [0, -1]] = 1
    occ[:, 100] = 1
    if open_gap:
        occ[40:60, 100] = 0
    return GridMap.from_array(occ, 0.05)


def test_walled_off_goal_is_no_path_quickly() -> None:
    checker = CollisionChecker(_walled(False), VEHICLE)
    result = HybridAStar(checker, PARAMS).plan((2.0, 2.5, 0.0), (8.0, 2.5, 0.0))
    assert result.status is PlanStatus.NO_PATH
    assert result.time_s < 1.0
    # with a gap of 1.0 m the 0.5 m wide vehicle gets through
    checker = CollisionChecker(_walled(True), VEHICLE)
    result = HybridAStar(checker, PARAMS).plan((2.0, 2.5, 0.0), (8.0, 2.5, 0.0))
    assert result.ok
    assert_valid(result, checker, (2.0, 2.5, 0.0), (8.0, 2.5, 0.0), PARAMS)


def test_gap_narrower_than_the_vehicle_exhausts_or_proves_unreachable() -> None:
    occ = np.zeros((100, 200), dtype=np.uint8)
    occ[[0, -1], :] = 1
    occ[:, [0, -1]] = 1
    occ[:, 100] = 1
    occ[45:53, 100] = 0  # 0.4 m gap, vehicle is 0.5 m wide
    checker = CollisionChecker(GridMap.from_array(occ, 0.05), VEHICLE)
    params = SearchParams(max_iterations=20_000, max_planning_time=5.0)
    result = HybridAStar(checker, params).plan((2.0, 2.5, 0.0), (8.0, 2.5, 0.0))
    assert result.status is PlanStatus.NO_PATH


def test_time_limit_is_a_hard_deadline() -> None:
    grid = maze_grid(60.0, 40.0, corridor_m=2.5, seed=2)
    checker = CollisionChecker(grid, VEHICLE)
    params = SearchParams(max_planning_time=0.002, heuristic_weight=1.0)
    planner = HybridAStar(checker, params)
    goal = (*maze_cell_centre(18, 11), math.pi)
    field = planner.heuristic_field(goal)  # bounded preprocessing, outside the search's deadline
    workspace = SearchWorkspace()  # as the service keeps one per thread: allocated by the first search
    planner.plan((*maze_cell_centre(0, 0), 0.0), goal, heuristic=field, workspace=workspace)
    result = planner.plan((*maze_cell_centre(0, 0), 0.0), goal, heuristic=field, workspace=workspace)
    assert result.status in (PlanStatus.TIMEOUT, PlanStatus.OK)
    assert result.time_s < 0.2
    if result.status is PlanStatus.TIMEOUT:
        assert "time limit" in result.message


def test_invalid_start_and_goal_statuses() -> None:
    grid = clutter_grid(10.0, 8.0, 0.05, n_boxes=0, box_m=(0.5, 0.5), seed=0)
    checker = CollisionChecker(grid, VEHICLE)
    planner = HybridAStar(checker, PARAMS)
    off = planner.plan((50.0, 1.0, 0.0), (5.0, 4.0, 0.0))
    assert off.status is PlanStatus.INVALID_START and off.error.code == "out_of_map"
    wall = planner.plan((5.0, 4.0, 0.0), (0.1, 4.0, 0.0))
    assert wall.status is PlanStatus.INVALID_GOAL and wall.error.code == "in_collision"
    with pytest.raises(InputError, match="start.y"):
        planner.plan((1.0, float("nan"), 0.0), (5.0, 4.0, 0.0))
    with pytest.raises(InputError, match="goal"):
        planner.plan((1.0, 1.0, 0.0), (5.0, 4.0))


def test_bad_parameters_name_the_field() -> None:
    grid = clutter_grid(10.0, 8.0, 0.05, n_boxes=0, box_m=(0.5, 0.5), seed=0)
    checker = CollisionChecker(grid, VEHICLE)
    for name, value in (("reverse_penalty", 0.5), ("max_planning_time", 0.0), ("lattice_resolution", -1.0),
                        ("angle_quantization_bins", 4), ("cusp_penalty", float("inf"))):
        with pytest.raises(InputError, match=name):
            HybridAStar(checker, SearchParams(**{name: value}))


# The ranges as the checks were written before the parameter table declared them.
RANGES = {
    "angle_quantization_bins": (7, "must be >= 8"), "reverse_penalty": (0.99, "must be >= 1"),
    "non_straight_penalty": (0.5, "must be >= 1"), "heuristic_weight": (0.0, "must be >= 1"),
    "change_penalty": (-0.1, "must be >= 0"), "cusp_penalty": (-1.0, "must be >= 0"),
    "tolerance": (-0.1, "must be >= 0"), "analytic_expansion_max_length": (-1.0, "must be >= 0"),
    "lookup_table_size": (-1.0, "must be >= 0"), "cost_penalty": (-1.0, "must be >= 0"),
    "inflation_radius": (-0.1, "must be >= 0"), "gear_heuristic": (-0.1, "must be >= 0"),
    "analytic_expansion_ratio": (0.0, "must be > 0"), "max_planning_time": (0.0, "must be > 0"),
    "lattice_resolution": (0.0, "must be > 0"), "path_spacing": (-0.05, "must be > 0"),
    "max_iterations": (0, "must be >= 1"), "analytic_candidates": (0, "must be >= 1"),
    "stall_expansions": (-1, "must be >= 0"),
}


def test_every_parameter_range_and_its_message() -> None:
    for name, (value, message) in RANGES.items():
        with pytest.raises(InputError) as caught:
            SearchParams(**{name: value}).validated()
        assert (caught.value.field, caught.value.value, caught.value.message) == (name, value, message)
    with pytest.raises(InputError, match="must be between 0 and 1"):
        SearchParams(gear_heuristic=1.5).validated()
    with pytest.raises(InputError, match="must be a finite number"):
        SearchParams(path_spacing=float("nan")).validated()
    assert SearchParams(angle_quantization_bins=8.5, gear_heuristic=1.0, allow_reverse=False).validated()
    assert {row.name for row in PARAMETERS} == {*RANGES, "allow_reverse"}


def test_the_parameter_table_fills_the_kernel_and_matches_the_docs() -> None:
    from pathlib import Path

    facade = {"radius", "prim_len", "prim_dth", "deadline", "goal_position_tolerance", "goal_heading_tolerance",
              "lattice", "nx", "ny", "bins", "field_cell", "inscribed_x", "inscribed_y", "fine_radius",
              "time_sign"}
    filled = [row.kernel for row in PARAMETERS if row.kernel is not None]
    assert len(set(filled)) == len(filled) and set(filled) | facade == set(KernelParams._fields)
    assert set(filled).isdisjoint(facade)
    docs = (Path(__file__).resolve().parents[1] / "docs" / "parameters.md").read_text(encoding="utf-8")
    listed = {}
    for line in docs.splitlines():
        cells = [c.strip() for c in line.split("|")[1:-1]]
        if len(cells) == 3 and cells[0].startswith("`"):
            listed[cells[0].strip("`")] = cells[1].split()[0].replace(",", "")
    assert list(listed) and set(listed) == {row.name for row in PARAMETERS}
    for row in PARAMETERS:
        assert row.kind(row.default) == row.kind(listed[row.name].replace("true", "1").replace("false", "")), row.name


def test_forward_only_vehicle_never_reverses_and_cusp_penalty_reduces_cusps() -> None:
    grid = clutter_grid(16.0, 12.0, 0.05, n_boxes=0, box_m=(0.5, 0.5), seed=0)
    start, goal = (8.0, 6.0, 0.0), (6.0, 6.0, 0.0)  # goal right behind the vehicle
    forward_only = Vehicle.rectangle(0.8, 0.5, 0.2, 0.8, allow_reverse=False)
    checker = CollisionChecker(grid, forward_only)
    result = HybridAStar(checker, PARAMS).plan(start, goal)
    assert result.ok and np.all(result.path.poses[:, 3] == 1)
    assert_valid(result, checker, start, goal, PARAMS)
    checker = CollisionChecker(grid, VEHICLE)
    cheap = HybridAStar(checker, SearchParams(cusp_penalty=0.0, reverse_penalty=1.0)).plan(start, goal)
    dear = HybridAStar(checker, SearchParams(cusp_penalty=50.0, reverse_penalty=1.0)).plan(start, goal)
    assert cheap.ok and dear.ok
    assert path_metrics(dear.path.poses).cusps <= path_metrics(cheap.path.poses).cusps
    assert np.any(cheap.path.poses[:, 3] == -1)  # backing up 2 m is the cheap way


def test_goal_region_ends_within_tolerance() -> None:
    grid = clutter_grid(16.0, 12.0, 0.05, n_boxes=0, box_m=(0.5, 0.5), seed=0)
    checker = CollisionChecker(grid, VEHICLE)
    planner = HybridAStar(checker, PARAMS)
    start, goal = (2.0, 2.0, 0.0), (12.0, 8.0, math.pi / 2)
    result = planner.plan(start, goal, goal_heading_tolerance=0.3, goal_position_tolerance=0.3)
    assert result.ok
    end = result.path.poses[-1]
    assert math.hypot(end[0] - goal[0], end[1] - goal[1]) <= 0.3 + 1e-9
    assert abs((end[2] - goal[2] + math.pi) % (2 * math.pi) - math.pi) <= 0.3 + 1e-9
    assert checker.path_free(result.path.poses)


def test_tolerance_gives_an_approximate_status_with_a_valid_path() -> None:
    checker = CollisionChecker(_walled(True), VEHICLE)
    params = SearchParams(max_iterations=50, tolerance=10.0, analytic_expansion_max_length=1.0)
    start, goal = (2.0, 1.0, 0.0), (8.0, 1.0, 0.0)  # the wall's gap is at y 2..3
    result = HybridAStar(checker, params).plan(start, goal)
    assert result.status is PlanStatus.APPROXIMATE and result.ok
    assert 0.0 < result.goal_error <= params.tolerance
    assert f"{result.goal_error:.3f} m from the goal" in result.message
    assert validate_path(result.path, checker, params.path_spacing) == []
    assert np.allclose(result.path.poses[0, :3], start, atol=1e-9)
    exact = HybridAStar(checker, replace(params, tolerance=0.0)).plan(start, goal)
    assert exact.status is PlanStatus.NO_PATH and not exact.ok


# The same property in 1.2 m corridors (walls 0.3 m) for the 0.6 x 0.4 m, R 0.6 m vehicle of the
# narrow benchmark: the vehicle can turn round in any cell, so every pair of cells is connected.
NARROW_VEHICLE = Vehicle.rectangle(0.6, 0.4, 0.1, 0.6)
NARROW_MAZE = dict(width_m=12.3, height_m=9.3, corridor_m=1.2, wall_m=0.3)
AXIS_HEADINGS = st.sampled_from([0.0, math.pi / 2, -math.pi, -math.pi / 2])


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=st.integers(0, 100_000),
    start_cell=st.tuples(st.integers(0, 7), st.integers(0, 5)),
    goal_cell=st.tuples(st.integers(0, 7), st.integers(0, 5)),
    start_heading=AXIS_HEADINGS,
    goal_heading=AXIS_HEADINGS,
)
def test_connected_poses_in_a_narrow_maze_are_always_found(seed, start_cell, goal_cell, start_heading,
                                                           goal_heading) -> None:
    grid = maze_grid(**NARROW_MAZE, seed=seed)
    checker = CollisionChecker(grid, NARROW_VEHICLE)
    start = (*maze_cell_centre(*start_cell, corridor_m=1.2, wall_m=0.3), start_heading)
    goal = (*maze_cell_centre(*goal_cell, corridor_m=1.2, wall_m=0.3), goal_heading)
    assert checker.pose_free(*start) and checker.pose_free(*goal)
    result = HybridAStar(checker, CONNECTED_PARAMS).plan(start, goal)
    assert result.ok, f"{result.status}: {result.message}"
    assert_valid(result, checker, start, goal, CONNECTED_PARAMS)
