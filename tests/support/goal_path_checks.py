"""Checks of a returned path written independently of the planner's checker: the vehicle
polygon (from the Vehicle's corners) tested against every occupied cell square near it with the
separating-axis test, at poses interpolated so no corner moves more than a quarter cell; the
curvature limit between samples; the gear column against the way the vehicle actually moves;
and the path's ends."""

from __future__ import annotations

import math

import numpy as np

from corridor.core.grid_map import GridMap


def _corners(polygon: np.ndarray, x: float, y: float, th: float) -> np.ndarray:
    c, s = math.cos(th), math.sin(th)
    return np.column_stack((x + c * polygon[:, 0] - s * polygon[:, 1], y + s * polygon[:, 0] + c * polygon[:, 1]))


def _hits(grid: GridMap, world: np.ndarray) -> bool:
    """True when the convex polygon ``world`` (world frame, grid yaw 0) meets an occupied cell
    square (touching counts) or leaves the grid: separating-axis test, vectorised over cells."""
    res = grid.resolution
    local = world - (grid.origin_x, grid.origin_y)
    rows, cols = grid.occupied.shape
    lo, hi = local.min(axis=0), local.max(axis=0)
    if lo[0] < 0 or lo[1] < 0 or hi[0] >= cols * res or hi[1] >= rows * res:
        return True
    c0, r0 = int(lo[0] // res), int(lo[1] // res)
    c1, r1 = int(hi[0] // res), int(hi[1] // res)
    rr, cc = np.nonzero(grid.occupied[r0:r1 + 1, c0:c1 + 1])
    if not len(rr):
        return False
    x0, y0 = (cc + c0) * res, (rr + r0) * res
    squares = np.stack([np.column_stack((x0, y0)), np.column_stack((x0 + res, y0)),
                        np.column_stack((x0 + res, y0 + res)), np.column_stack((x0, y0 + res))], axis=1)
    separated = (squares[:, :, 0].min(axis=1) > hi[0]) | (squares[:, :, 0].max(axis=1) < lo[0])
    separated |= (squares[:, :, 1].min(axis=1) > hi[1]) | (squares[:, :, 1].max(axis=1) < lo[1])
    n = len(local)
    for i in range(n):
        a, b = local[i], local[(i + 1) % n]
        normal = np.array([b[1] - a[1], a[0] - b[0]])
        poly = local @ normal
        cells = squares @ normal
        separated |= (cells.min(axis=1) > poly.max()) | (cells.max(axis=1) < poly.min())
    return bool(np.any(~separated))


def path_problems(poses: np.ndarray, grid: GridMap, polygon: np.ndarray, radius: float,
                  start=None, goal=None, max_step: float = 0.08) -> list[str]:
    """What is wrong with ``poses`` (x, y, theta, gear) for a vehicle ``polygon`` (vehicle frame,
    convex) of minimum turning ``radius`` on ``grid``; [] when nothing is."""
    problems = []
    if start is not None and np.max(np.abs(poses[0, :2] - np.asarray(start[:2]))) > 1e-6:
        problems.append(f"starts at {poses[0, :3]}, not {start}")
    if goal is not None and np.max(np.abs(poses[-1, :2] - np.asarray(goal[:2]))) > 1e-6:
        problems.append(f"ends at {poses[-1, :3]}, not {goal}")
    d = np.diff(poses[:, :2], axis=0)
    steps = np.hypot(d[:, 0], d[:, 1])
    if steps.max() > max_step:
        problems.append(f"a step of {steps.max():.3f} m")
    turn = np.abs(np.angle(np.exp(1j * np.diff(poses[:, 2]))))
    if np.any(turn > steps / radius * 1.05 + 1e-9):
        problems.append("a turn sharper than the turning radius")
    along = d[:, 0] * np.cos(poses[:-1, 2]) + d[:, 1] * np.sin(poses[:-1, 2])
    moving = steps > 1e-6
    if np.any(np.sign(along[moving]) != poses[:-1, 3][moving]):
        problems.append("a gear that does not match the motion")
    reach = float(np.max(np.hypot(polygon[:, 0], polygon[:, 1])))
    quarter = grid.resolution / 4
    for i in range(len(poses) - 1):
        (xa, ya, ta), (xb, yb, tb) = poses[i, :3], poses[i + 1, :3]
        dt = math.remainder(tb - ta, math.tau)
        n = max(1, math.ceil((math.hypot(xb - xa, yb - ya) + abs(dt) * reach) / quarter))
        for k in range(n + 1):
            f = k / n
            if _hits(grid, _corners(polygon, xa + f * (xb - xa), ya + f * (yb - ya), ta + f * dt)):
                problems.append(f"the footprint meets an obstacle between poses {i} and {i + 1}")
                return problems
    return problems
