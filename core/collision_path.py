"""Checks of a whole pose path: the continuous collision test between consecutive poses, and the
clearance of the footprint outline along the path."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .collision_pose import new_scratch, pose_collides
from .geometry import SQRT2, wrap_angle_scalar


@njit(cache=True, nogil=True)
def path_segment_collisions(
    poses: np.ndarray,
    polygon: np.ndarray,
    prefix: np.ndarray,
    dist: np.ndarray,
    resolution: float,
    circles: np.ndarray,
    reach: float,
) -> np.ndarray:
    """Flags per pose i: 1 when pose i, or the motion from pose i-1 to pose i interpolated so no
    footprint point moves more than half a cell between tests, collides. ``reach`` = largest
    distance of a footprint vertex from the reference point."""
    n = poses.shape[0]
    flags = np.zeros(n, dtype=np.uint8)
    if n == 0:
        return flags
    scratch = new_scratch(polygon)
    if pose_collides(poses[0, 0], poses[0, 1], poses[0, 2], polygon, prefix, dist, resolution, circles, scratch):
        flags[0] = 1
    half = 0.5 * resolution
    for i in range(1, n):
        x0, y0, t0 = poses[i - 1, 0], poses[i - 1, 1], poses[i - 1, 2]
        dx = poses[i, 0] - x0
        dy = poses[i, 1] - y0
        dt = wrap_angle_scalar(poses[i, 2] - t0)
        move = math.sqrt(dx * dx + dy * dy) + reach * abs(dt)
        steps = max(1, int(math.ceil(move / half)))
        for k in range(1, steps + 1):
            f = k / steps
            if pose_collides(
                x0 + f * dx, y0 + f * dy, t0 + f * dt, polygon, prefix, dist, resolution, circles, scratch
            ):
                flags[i] = 1
                break
    return flags


@njit(cache=True, nogil=True)
def outline_clearance(
    poses: np.ndarray, polygon: np.ndarray, dist: np.ndarray, resolution: float
) -> float:
    """Smallest distance from the footprint outline (sampled every cell) to an occupied cell
    centre minus half a cell, over all poses; 0 when the outline touches an obstacle."""
    rows, cols = dist.shape
    inv_res = 1.0 / resolution
    best = 1e18
    k = polygon.shape[0]
    for p in range(poses.shape[0]):
        c = math.cos(poses[p, 2])
        s = math.sin(poses[p, 2])
        for i in range(k):
            j = (i + 1) % k
            ax, ay = polygon[i, 0], polygon[i, 1]
            bx, by = polygon[j, 0], polygon[j, 1]
            length = math.hypot(bx - ax, by - ay)
            m = max(1, int(math.ceil(length * inv_res)))
            for q in range(m):
                f = q / m
                vx = ax + f * (bx - ax)
                vy = ay + f * (by - ay)
                wx = poses[p, 0] + c * vx - s * vy
                wy = poses[p, 1] + s * vx + c * vy
                row = int(math.floor(wy * inv_res))
                col = int(math.floor(wx * inv_res))
                if row < 0 or col < 0 or row >= rows or col >= cols:
                    return 0.0
                d = dist[row, col] - 0.5 * resolution
                if d < best:
                    best = d
    return max(best, 0.0)


@njit(cache=True, nogil=True)
def _pose_outline_clearance(
    x: float, y: float, theta: float, polygon: np.ndarray, dist: np.ndarray, resolution: float, best: float
) -> float:
    """``outline_clearance`` of one pose, started from ``best`` (the smaller of both; -1 when an
    outline sample leaves the grid)."""
    rows, cols = dist.shape
    inv_res = 1.0 / resolution
    c = math.cos(theta)
    s = math.sin(theta)
    k = polygon.shape[0]
    for i in range(k):
        j = (i + 1) % k
        ax, ay = polygon[i, 0], polygon[i, 1]
        bx, by = polygon[j, 0], polygon[j, 1]
        length = math.hypot(bx - ax, by - ay)
        m = max(1, int(math.ceil(length * inv_res)))
        for q in range(m):
            f = q / m
            vx = ax + f * (bx - ax)
            vy = ay + f * (by - ay)
            wx = x + c * vx - s * vy
            wy = y + s * vx + c * vy
            row = int(math.floor(wy * inv_res))
            col = int(math.floor(wx * inv_res))
            if row < 0 or col < 0 or row >= rows or col >= cols:
                return -1.0
            d = dist[row, col] - 0.5 * resolution
            if d < best:
                best = d
    return best


@njit(cache=True, nogil=True)
def bounded_outline_clearance(
    poses: np.ndarray, polygon: np.ndarray, circles: np.ndarray, reach: float, dist: np.ndarray,
    resolution: float, bound: float,
) -> float:
    """``min(bound, outline_clearance(poses, ...))``, exactly, without sampling the outline at every
    pose. ``circles`` (rows 1.., vehicle frame (cx, cy, r)) cover ``polygon``; ``reach`` bounds its
    vertices' distance from the reference point. A pose's outline clearance is at least
    ``min_i(dist at circle i's centre cell - r_i - sqrt(2) * resolution) - resolution / 2`` (the
    distance transform is 1-Lipschitz between cell centres, and a point of the circle lies within
    ``r_i + sqrt(2) * resolution`` of its centre's cell centre): poses are visited by that lower
    bound, smallest first, and the outline is sampled only while the bound is below the smallest
    clearance found so far (a pose whose outline may leave the grid is always sampled)."""
    n = poses.shape[0]
    best = bound
    if n == 0:
        return max(best, 0.0)
    rows, cols = dist.shape
    inv_res = 1.0 / resolution
    width, height = cols * resolution, rows * resolution
    edge = reach
    for i in range(1, circles.shape[0]):
        edge = max(edge, math.hypot(circles[i, 0], circles[i, 1]))
    edge += resolution  # every outline sample and circle centre of a pose this far inside is on the grid
    lower = np.empty(n)
    for p in range(n):
        x, y = poses[p, 0], poses[p, 1]
        if not (x - edge >= 0.0 and y - edge >= 0.0 and x + edge < width and y + edge < height):
            lower[p] = -math.inf
            continue
        c = math.cos(poses[p, 2])
        s = math.sin(poses[p, 2])
        lo = math.inf
        for i in range(1, circles.shape[0]):
            ox = x + c * circles[i, 0] - s * circles[i, 1]
            oy = y + s * circles[i, 0] + c * circles[i, 1]
            v = dist[int(math.floor(oy * inv_res)), int(math.floor(ox * inv_res))] - circles[i, 2]
            lo = min(lo, v)
        lower[p] = lo - SQRT2 * resolution - 0.5 * resolution - 1e-9  # (rounding)
    # the pose of the smallest bound first (it sets a tight ``best``), then the others in order,
    # skipping every bound at or above ``best``: the result is the same in any order (every pose
    # whose bound is below the final clearance is sampled), and no sort is needed (np.argsort
    # compiles numba's quicksort for about 3 CPU seconds on a cold start)
    first = 0
    for p in range(1, n):
        if lower[p] < lower[first]:
            first = p
    for k in range(-1, n):
        p = first if k < 0 else k
        if lower[p] >= best or (k >= 0 and p == first):
            continue
        value = _pose_outline_clearance(poses[p, 0], poses[p, 1], poses[p, 2], polygon, dist, resolution, best)
        if value < 0.0:
            return 0.0
        best = value
    return max(best, 0.0)
