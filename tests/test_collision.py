"""Collision checker against brute-force geometry on small random grids."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from corridor.core.collision import CollisionChecker
from corridor.core.distance import obstacle_distance
from corridor.core.errors import InCollisionError, InputError, OutOfMapError
from corridor.core.grid_map import GridMap
from corridor.core.vehicle import Vehicle

RES = 0.1


def _inside(px: float, py: float, poly: np.ndarray) -> bool:
    """Even-odd rule of the brute-force reference, written out here on purpose (not the kit's
    ``point_in_rings``: the reference stays independent of the code under test)."""
    inside = False
    n = len(poly)
    for i in range(n):
        (xa, ya), (xb, yb) = poly[i], poly[(i + 1) % n]
        if (ya > py) != (yb > py) and px < xa + (py - ya) * (xb - xa) / (yb - ya):
            inside = not inside
    return inside


def _segments_cross(a, b, c, d) -> bool:
    def orient(p, q, r):
        return (q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0])

    def on_segment(p, q, r):  # r collinear with p-q: inside its bounding box?
        return min(p[0], q[0]) <= r[0] <= max(p[0], q[0]) and min(p[1], q[1]) <= r[1] <= max(p[1], q[1])

    d1, d2 = orient(c, d, a), orient(c, d, b)
    d3, d4 = orient(a, b, c), orient(a, b, d)
    if ((d1 > 0 and d2 < 0) or (d1 < 0 and d2 > 0)) and ((d3 > 0 and d4 < 0) or (d3 < 0 and d4 > 0)):
        return True
    return (
        (d1 == 0 and on_segment(c, d, a))
        or (d2 == 0 and on_segment(c, d, b))
        or (d3 == 0 and on_segment(a, b, c))
        or (d4 == 0 and on_segment(a, b, d))
    )


def _brute_hits(occ: np.ndarray, poly: np.ndarray, res: float) -> bool:
    """Cell squares intersecting the polygon (touching counts), off-grid counts as a hit."""
    rows, cols = occ.shape
    if poly[:, 0].min() < 0 or poly[:, 1].min() < 0 or poly[:, 0].max() >= cols * res or poly[:, 1].max() >= rows * res:
        return True
    for r in range(rows):
        for c in range(cols):
            if not occ[r, c]:
                continue
            x0, y0, x1, y1 = c * res, r * res, (c + 1) * res, (r + 1) * res
            corners = [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
            if any(_inside(x, y, poly) for x, y in corners):
                return True
            if any(x0 <= vx <= x1 and y0 <= vy <= y1 for vx, vy in poly):
                return True
            for i in range(len(poly)):
                a, b = poly[i], poly[(i + 1) % len(poly)]
                for k in range(4):
                    if _segments_cross(a, b, corners[k], corners[(k + 1) % 4]):
                        return True
    return False


def _world_polygon(vehicle: Vehicle, x: float, y: float, th: float) -> np.ndarray:
    c, s = math.cos(th), math.sin(th)
    p = vehicle.collision_polygon
    return np.column_stack([x + c * p[:, 0] - s * p[:, 1], y + s * p[:, 0] + c * p[:, 1]])


@settings(max_examples=150, deadline=None)
@given(
    seed=st.integers(0, 10_000),
    x=st.floats(0.8, 2.2),
    y=st.floats(0.8, 2.2),
    th=st.floats(-math.pi, math.pi),
    concave=st.booleans(),
)
def test_exact_pose_test_matches_brute_force(seed: int, x: float, y: float, th: float, concave: bool) -> None:
    rng = np.random.default_rng(seed)
    occ = (rng.random((30, 30)) < 0.03).astype(np.uint8)
    grid = GridMap.from_array(occ, RES)
    if concave:
        footprint = [[-0.3, -0.3], [0.5, -0.3], [0.5, 0.3], [0.1, 0.05], [-0.3, 0.3]]
        vehicle = Vehicle(np.array(footprint), 1.0)
    else:
        vehicle = Vehicle.rectangle(0.9, 0.5, 0.2, 1.0)
    checker = CollisionChecker(grid, vehicle)
    # keep edges off exact cell boundaries, where touching is decided by rounding on both sides
    x, y = x + 1.234567e-4, y + 7.654321e-5
    expected = _brute_hits(occ, _world_polygon(vehicle, x, y, th), RES)
    assert checker.pose_free(x, y, th) == (not expected)


def test_distance_transform_matches_brute_force() -> None:
    rng = np.random.default_rng(3)
    occ = (rng.random((25, 40)) < 0.05).astype(np.uint8)
    dist = obstacle_distance(occ, 0.5)
    rr, cc = np.nonzero(occ)
    rows, cols = occ.shape
    for r in range(rows):
        for c in range(cols):
            border = min(r + 1, c + 1, rows - r, cols - c)
            best = min(border, np.min(np.hypot(rr - r, cc - c)) if len(rr) else np.inf)
            assert dist[r, c] == pytest.approx(best * 0.5, abs=1e-9)


def test_continuous_check_catches_a_thin_wall_between_samples() -> None:
    occ = np.zeros((40, 80), dtype=np.uint8)
    occ[:, 40] = 1  # a one-cell wall at x = 4.0 .. 4.1
    occ[:5, 40] = 0
    grid = GridMap.from_array(occ, RES)
    checker = CollisionChecker(grid, Vehicle.rectangle(0.4, 0.3, 0.1, 0.5))
    poses = np.array([[3.0, 2.0, 0.0, 1.0], [5.5, 2.0, 0.0, 1.0]])
    assert checker.pose_free(3.0, 2.0, 0.0) and checker.pose_free(5.5, 2.0, 0.0)
    assert list(checker.path_collisions(poses)) == [1]
    below = np.array([[3.0, 0.25, 0.0, 1.0], [5.5, 0.25, 0.0, 1.0]])
    assert checker.path_free(below)


def test_rotation_between_samples_is_checked() -> None:
    occ = np.zeros((40, 40), dtype=np.uint8)
    occ[20, 27] = 1  # hit only by the vehicle's nose while it turns on the spot
    grid = GridMap.from_array(occ, RES)
    checker = CollisionChecker(grid, Vehicle.rectangle(1.0, 0.2, 0.0, 0.5))
    x, y = 2.0, 1.5
    assert checker.pose_free(x, y, 0.0) and checker.pose_free(x, y, math.pi / 2)
    assert not checker.path_free(np.array([[x, y, 0.0, 1.0], [x, y, math.pi / 2, 1.0]]))


def test_padding_and_map_border() -> None:
    grid = GridMap.from_array(np.zeros((20, 20), dtype=np.uint8), RES)
    plain = CollisionChecker(grid, Vehicle.rectangle(0.6, 0.4, 0.3, 1.0))
    padded = CollisionChecker(grid, Vehicle.rectangle(0.6, 0.4, 0.3, 1.0, padding=0.15))
    assert plain.pose_free(1.0, 0.3, 0.0)
    assert not padded.pose_free(1.0, 0.3, 0.0)
    assert not plain.pose_free(0.2, 1.0, 0.0)  # rear sticks out of the map


def test_check_pose_errors_name_the_field() -> None:
    occ = np.zeros((20, 20), dtype=np.uint8)
    occ[10, 10] = 1
    checker = CollisionChecker(GridMap.from_array(occ, RES), Vehicle.rectangle(0.4, 0.3, 0.1, 0.5))
    with pytest.raises(OutOfMapError, match="start"):
        checker.check_pose("start", (5.0, 1.0, 0.0))
    with pytest.raises(InCollisionError, match="goal"):
        checker.check_pose("goal", (1.05, 1.05, 0.0))
    with pytest.raises(InputError, match="start.theta"):
        checker.check_pose("start", (1.0, 1.0, float("nan")))


def test_vehicle_rejects_bad_values() -> None:
    with pytest.raises(InputError, match="min_turning_radius"):
        Vehicle.rectangle(1.0, 0.5, 0.2, 0.0)
    with pytest.raises(InputError, match="footprint"):
        Vehicle(np.array([[0, 0], [1, 1]]), 1.0)
    with pytest.raises(InputError, match="padding"):
        Vehicle.rectangle(1.0, 0.5, 0.2, 1.0, padding=-0.1)


def test_in_collision_error_names_the_pose_and_the_clearance_found_and_needed() -> None:
    occ = np.zeros((40, 40), dtype=np.uint8)
    occ[20, 20] = 1  # the square [1.0, 1.05] x [1.0, 1.05] m
    checker = CollisionChecker(GridMap.from_array(occ, 0.05), Vehicle.rectangle(0.4, 0.3, 0.1, 0.5, padding=0.05))
    pose = (0.67, 1.02, 0.0)  # front edge at x = 0.97: 0.03 m short of the cell, inside the padding
    assert checker.footprint_clearance(*pose) == pytest.approx(0.03, abs=1e-9)
    with pytest.raises(InCollisionError) as info:
        checker.check_pose("goal", pose)
    text = str(info.value)
    assert "(0.670, 1.020, 0.000)" in text and "clearance 0.030 m" in text and "0.050 m needed" in text
    assert checker.footprint_clearance(0.8, 1.02, 0.0) == 0.0  # overlapping
    assert checker.pose_free(0.5, 1.02, 0.0) and checker.footprint_clearance(0.5, 1.02, 0.0) > 0.05


def test_clearance_is_the_outline_clearance_of_every_pose_at_most_the_bound() -> None:
    """``clearance`` visits poses by their covering-circle bound (through the binary heap) and
    samples few outlines, yet equals the outline clearance sampled at every pose, capped at the bound."""
    from corridor.core.collision_path import outline_clearance

    occupied = np.zeros((80, 120), dtype=np.uint8)
    occupied[30:50, 55:65] = 1
    occupied[:, :2] = 1
    checker = CollisionChecker(GridMap(occupied, 0.05), Vehicle.rectangle(0.5, 0.3, 0.1, 0.4))
    rng = np.random.default_rng(7)
    poses = np.column_stack([rng.uniform(0.9, 2.2, 300), rng.uniform(0.5, 3.5, 300), rng.uniform(-3, 3, 300)])
    local = checker._local(poses)  # noqa: SLF001 - the kernel's own frame
    every = float(outline_clearance(local, checker.outline, checker.distance, checker.grid.resolution))
    assert 0.0 < every < 1.0
    for bound in (math.inf, every + 0.3, every, every / 2, 0.0):
        assert checker.clearance(poses, bound) == min(bound, every)
