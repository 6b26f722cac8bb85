"""The traffic cell model (corridor.core.traffic.cells) on the default plant: a timed plan's cell
windows contain the exact footprint at any time, cells are named by their zone, time_path follows
the parts' speed pieces."""

from __future__ import annotations

import math

import numpy as np
import pytest
from support.spacetime import TimedTrack, convex_polygons_overlap, poses_at
from support.traffic_scenario import default_grid, planned

from corridor.core.path import step_lengths
from corridor.core.traffic.cells import path_cell_windows, sample_poses
from corridor.core.traffic.schedule import TrafficSettings
from corridor.core.traffic.timeline import time_path, wait_points


def _bounds(parts):
    return [p[:3] for p in parts], [p[3] for p in parts]


def _cells_under(polygon: np.ndarray, grid) -> list[str]:
    """Names of the cells whose squares the world polygon overlaps (own SAT, no cell model code)."""
    (x0, y0), (x1, y1) = polygon.min(axis=0), polygon.max(axis=0)
    out = []
    for i in range(math.floor((x0 - grid.origin_x) / grid.size), math.floor((x1 - grid.origin_x) / grid.size) + 1):
        for j in range(math.floor((y0 - grid.origin_y) / grid.size), math.floor((y1 - grid.origin_y) / grid.size) + 1):
            sx, sy = grid.origin_x + i * grid.size, grid.origin_y + j * grid.size
            square = np.array([[sx, sy], [sx + grid.size, sy], [sx + grid.size, sy + grid.size], [sx, sy + grid.size]])
            if convex_polygons_overlap(polygon, square):
                zone = grid.area_of(sx + grid.size / 2, sy + grid.size / 2) if grid.area_of else None
                out.append(f"{zone or 'free'}/{i},{j}")
    return out


@pytest.mark.parametrize(("start", "goal"), [("11", "20"), ("17", "14")])
def test_cell_windows_contain_the_footprint_at_random_times(default_plant, start, goal):
    path, parts = planned(start, goal)
    grid = default_grid()
    bounds, durations = _bounds(parts)
    t = time_path(path.poses, bounds, durations, 5000.0)
    polygon = default_plant.profile(None).vehicle.footprint
    windows = path_cell_windows(grid, path.poses, polygon, t, TrafficSettings().margin_m)
    rng = np.random.default_rng(25)
    times = np.sort(rng.uniform(t[0], t[-1], 300))
    at = poses_at([TimedTrack(path.poses, t)], times)
    checked = 0
    for when, pose in zip(times.tolist(), at, strict=True):
        c, s = math.cos(pose[2]), math.sin(pose[2])
        world = np.column_stack((pose[0] + c * polygon[:, 0] - s * polygon[:, 1],
                                 pose[1] + s * polygon[:, 0] + c * polygon[:, 1]))
        for name in _cells_under(world, grid):
            assert name in windows, f"cell {name} under the footprint at t={when:.3f} has no window"
            first, last = windows[name]
            assert first <= when <= last, f"cell {name} at t={when:.3f} outside its window [{first:.3f}, {last:.3f}]"
            checked += 1
    assert checked > 300 * 8


def test_cells_are_named_by_their_zone(default_plant):
    grid = default_grid()
    station = default_plant.stations["14"]
    zone = default_plant.area_of(station.pose[0], station.pose[1])
    i = math.floor((station.pose[0] - grid.origin_x) / grid.size)
    j = math.floor((station.pose[1] - grid.origin_y) / grid.size)
    key = (i + (1 << 20)) * (1 << 21) + (j + (1 << 20))
    assert grid.name(key) == f"{zone}/{i},{j}" and zone == station.zone
    outside = (-50 + (1 << 20)) * (1 << 21) + (-50 + (1 << 20))
    assert grid.name(outside) == "free/-50,-50"


def test_time_path_follows_the_speed_pieces(default_plant):
    path, parts = planned("11", "14")
    bounds, durations = _bounds(parts)
    t = time_path(path.poses, bounds, durations, 100.0)
    assert t[0] == 100.0 and np.all(np.diff(t) >= 0)
    assert t[-1] - t[0] == pytest.approx(sum(d.duration for d in durations))
    speeds = default_plant.profile(None).speeds
    corridor = next(p for p in parts if p[0] == "corridor")
    a, b = corridor[1], corridor[2] - 1  # a corridor part's poses: from the joint to its last pose
    assert t[b] - t[a - 1] == pytest.approx(corridor[3].duration)
    if len(corridor[3].pieces) == 1:
        ds = step_lengths(path.poses[a - 1: b + 1])
        assert np.allclose(np.diff(t[a - 1: b + 1]), ds / speeds.corridor)


def test_samples_keep_the_wait_points_and_cover_every_step(default_plant):
    path, parts = planned("11", "20")
    bounds, _ = _bounds(parts)
    waits = wait_points(bounds, len(path.poses))
    hull = default_plant.profile(None).vehicle.collision_polygon
    samples = sample_poses(path.poses, hull, 0.1, waits)
    assert set(waits) <= set(samples.index.tolist())
    assert samples.index[0] == 0 and samples.index[-1] == len(path.poses) - 1
    assert np.all(samples.radii >= 0.1) and np.all(samples.radii <= 0.1 + 0.2)
