"""Checks of a returned path written out here, apart from the planner's own checker and
``validate_path``: ends where asked, small steps, turns no tighter than the vehicle's radius,
a gear on every step, and the vehicle's footprint on free cells of the occupancy grid at every
pose (points sampled over the footprint's outline and inside it, mapped to cells by hand)."""

from __future__ import annotations

import math

import numpy as np

#: How far (m, rad) a path's ends may lie from the asked poses (headings in plant files have 4 decimals).
END_TOL = 1e-4


def footprint_points(polygon: np.ndarray, spacing: float) -> np.ndarray:
    """Points on the outline of ``polygon`` (vehicle frame) and on a grid inside it, ``spacing`` apart."""
    outline = []
    for a, b in zip(polygon, np.roll(polygon, -1, axis=0), strict=True):
        n = max(2, int(math.ceil(float(np.hypot(*(b - a))) / spacing)) + 1)
        outline.append(a + np.linspace(0.0, 1.0, n)[:, None] * (b - a))
    x0, y0 = polygon.min(axis=0)
    x1, y1 = polygon.max(axis=0)
    xs, ys = np.meshgrid(np.arange(x0, x1, spacing), np.arange(y0, y1, spacing))
    cand = np.column_stack([xs.ravel(), ys.ravel()])
    inside = np.zeros(len(cand), dtype=bool)
    for a, b in zip(polygon, np.roll(polygon, -1, axis=0), strict=True):  # even-odd rule
        crosses = (a[1] > cand[:, 1]) != (b[1] > cand[:, 1])
        with np.errstate(divide="ignore", invalid="ignore"):
            x_at = a[0] + (cand[:, 1] - a[1]) * (b[0] - a[0]) / (b[1] - a[1])
        inside ^= crosses & (cand[:, 0] < x_at)
    return np.vstack([*outline, cand[inside]])


def path_problems(poses: np.ndarray, start, goal, grid, vehicle, spacing: float) -> list[str]:
    """What is wrong with ``poses`` (rows x, y, theta, gear) from ``start`` to ``goal`` on
    ``grid`` (an occupancy grid without rotation) for ``vehicle``; empty when nothing is."""
    problems = []
    for name, pose, want in (("starts", poses[0], start), ("ends", poses[-1], goal)):
        off = max(abs(pose[0] - want[0]), abs(pose[1] - want[1]), abs(math.remainder(pose[2] - want[2], math.tau)))
        if off > END_TOL:
            problems.append(f"{name} at {pose[:3]}, not {want}")
    steps = np.hypot(np.diff(poses[:, 0]), np.diff(poses[:, 1]))
    if len(steps) and steps.max() > 1.6 * spacing:
        problems.append(f"a step of {steps.max():.3f} m (spacing {spacing} m)")
    turns = np.abs(np.remainder(np.diff(poses[:, 2]) + math.pi, math.tau) - math.pi)
    too_tight = turns > steps / vehicle.min_turning_radius * 1.05 + 1e-9
    if too_tight.any():
        problems.append(f"{int(too_tight.sum())} steps turn tighter than radius {vehicle.min_turning_radius} m")
    if not np.all(np.isin(poses[:-1, 3], (-1.0, 1.0))):
        problems.append("a step without a gear of +1 or -1")
    assert grid.origin_yaw == 0.0, "these checks map points to cells without rotation"
    pts = footprint_points(np.asarray(vehicle.collision_polygon, dtype=float), grid.resolution / 2)
    occupied = np.asarray(grid.occupied, dtype=bool)
    rows, cols = occupied.shape
    for x, y, th, _ in poses:
        c, s = math.cos(th), math.sin(th)
        wx = x + c * pts[:, 0] - s * pts[:, 1]
        wy = y + s * pts[:, 0] + c * pts[:, 1]
        ci = np.floor((wx - grid.origin_x) / grid.resolution).astype(int)
        ri = np.floor((wy - grid.origin_y) / grid.resolution).astype(int)
        if ci.min() < 0 or ri.min() < 0 or ci.max() >= cols or ri.max() >= rows:
            problems.append(f"footprint leaves the map at ({x:.3f}, {y:.3f}, {th:.3f})")
            break
        if occupied[ri, ci].any():
            problems.append(f"footprint on an occupied cell at ({x:.3f}, {y:.3f}, {th:.3f})")
            break
    return problems
