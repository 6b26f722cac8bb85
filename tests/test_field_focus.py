"""A new goal's 2D field is a backward A* aimed at the first cell asked (``field_search``): a plan
towards a goal seen for the first time settles only what its search needed, far fewer cells than
the free cells of a big map and fewer than a plain backward Dijkstra would to reach the same
start, and every settled value equals the whole-map field, so the same path comes out."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from corridor.core.collision import CollisionChecker
from corridor.core.grid_map import load_ros_map
from corridor.core.heuristic import distance_field
from corridor.core.plant import load_plant
from corridor.core.search import HybridAStar, SearchParams
from corridor.core.vehicle import Vehicle

ROOT = Path(__file__).resolve().parents[1]
LGSVL = ROOT.parent / "shared" / "maps" / "lgsvl_warehouse" / "warehouse.yaml"


def _goal_cell(planner: HybridAStar, goal) -> tuple[int, int]:
    gx, gy, gt = planner.checker.grid.world_to_local(*goal)
    cx, cy = planner._inscribed_centre(gx, gy, gt)  # noqa: SLF001 - the field's own goal cell
    cell = planner.lattice.field_size
    return int(cx / cell), int(cy / cell)


def _free_poses(checker: CollisionChecker, rng: np.random.Generator, count: int) -> list[tuple[float, float, float]]:
    grid, poses = checker.grid, []
    while len(poses) < count:
        pose = (float(rng.uniform(0, grid.width_m)), float(rng.uniform(0, grid.height_m)),
                float(rng.uniform(-math.pi, math.pi)))
        if checker.pose_free(*pose):
            poses.append(pose)
    return poses


def _far_pair(planner: HybridAStar, rng: np.random.Generator, span: float):
    """A start and goal ``span`` m or more apart that the 2D field joins."""
    while True:
        a, b = _free_poses(planner.checker, rng, 2)
        if math.hypot(a[0] - b[0], a[1] - b[1]) < span:
            continue
        probe = planner.heuristic_field(b, complete=True)
        if math.isfinite(probe.at(*planner._inscribed_centre(*planner.checker.grid.world_to_local(*a)))):  # noqa: SLF001
            return a, b


def _settled(field) -> np.ndarray:
    """The cells the lazy field has settled (a known value; the goal cell holds 0.0)."""
    return field.state.values != 0.0


@pytest.mark.skipif(not LGSVL.exists(), reason="public maps not present (../shared/maps)")
def test_a_new_goal_on_a_big_map_settles_what_the_search_needed_and_the_values_are_exact() -> None:
    grid = load_ros_map(LGSVL)
    planner = HybridAStar(CollisionChecker(grid, Vehicle.rectangle(0.9, 0.6, 0.2, 0.7)), SearchParams())
    rng = np.random.default_rng(23)
    lat = planner.lattice
    free = int(np.count_nonzero(lat.weights))
    for _ in range(3):
        start, goal = _far_pair(planner, rng, 30.0)
        lazy = planner.heuristic_field(goal)
        result = planner.plan(start, goal, heuristic=lazy)
        assert result.ok, result.message
        settled = _settled(lazy)
        full = distance_field(lat.weights, *_goal_cell(planner, goal), lat.field_size)
        assert np.array_equal(lazy.state.values[settled], full[settled])  # exact wherever computed
        # a plain backward Dijkstra settles every cell nearer the goal than the start before it gets there
        start_value = lazy.at(*planner._inscribed_centre(*grid.world_to_local(*start)))  # noqa: SLF001
        dijkstra = int(np.count_nonzero(full <= start_value))
        assert np.count_nonzero(settled) < free / 5, (np.count_nonzero(settled), free)
        assert np.count_nonzero(settled) < dijkstra / 2, (np.count_nonzero(settled), dijkstra)
        assert not lazy.complete
        again = planner.plan(start, goal, heuristic=planner.heuristic_field(goal, complete=True))
        assert np.array_equal(again.path.poses, result.path.poses)  # the same path as on the whole-map field


def test_plans_on_a_fresh_field_equal_plans_on_the_complete_field_on_the_shipped_plant() -> None:
    profile = load_plant(ROOT / "maps" / "warehouse_plant.yaml").profile()
    planner = profile.planner
    rng = np.random.default_rng(7)
    for _ in range(4):
        start, goal = _far_pair(planner, rng, 10.0)
        lazy = planner.heuristic_field(goal)
        first = planner.plan(start, goal, heuristic=lazy)
        second = planner.plan(start, goal, heuristic=planner.heuristic_field(goal, complete=True))
        assert first.status == second.status and first.expansions == second.expansions
        if first.ok:
            assert np.array_equal(first.path.poses, second.path.poses)
        settled = _settled(lazy)
        full = distance_field(planner.lattice.weights, *_goal_cell(planner, goal), planner.lattice.field_size)
        assert np.array_equal(lazy.state.values[settled], full[settled])
        assert lazy.values.tolist() == full.tolist()  # completed later (the focus kept): still the same field


def _owner(array: np.ndarray):
    """The object that owns an array's memory (numpy's base chain, through a memoryview)."""
    while isinstance(array, np.ndarray) and array.base is not None:
        array = array.base
    return array.obj if isinstance(array, memoryview) else array


def test_a_new_goals_large_arrays_are_fresh_zero_pages_not_a_cleared_heap_block() -> None:
    import mmap

    from corridor.core.field_search import ZEROED_MAP_BYTES, zeroed

    big = zeroed((600, 600), np.float64)
    assert big.nbytes >= ZEROED_MAP_BYTES and isinstance(_owner(big), mmap.mmap)
    assert big.flags.writeable and big.flags.c_contiguous and not big.any()
    big[3, 4] = 1.5
    assert big.sum() == 1.5
    small = zeroed(16, np.int64)
    assert small.dtype == np.int64 and not small.any()
    profile = load_plant(ROOT / "maps" / "warehouse_plant.yaml").profile()
    state = profile.planner.heuristic_field((5.0, 5.0, 0.0)).state
    assert not state.values.any() and np.count_nonzero(state.reached) == 1  # only the goal cell is seeded
    for array in (state.values, state.reached):
        assert array.nbytes < ZEROED_MAP_BYTES or isinstance(_owner(array), mmap.mmap)
