"""Shared 2D geometry helpers: angle wrapping, polygon area, point-segment distance and the
covering-circles quick accept of a footprint against an obstacle distance transform.

The ``@njit`` helpers are called from the numba kernels (inlined there) and from Python."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

TWO_PI = 2.0 * math.pi
SQRT2 = math.sqrt(2.0)


def wrap_angle(a: np.ndarray | float) -> np.ndarray | float:
    """Angle(s) wrapped to [-pi, pi) (scalars or arrays, numpy)."""
    return (np.asarray(a) + math.pi) % (2.0 * math.pi) - math.pi


@njit(cache=True, nogil=True)
def wrap_angle_scalar(a: float) -> float:
    """One angle wrapped to [-pi, pi) (the same formula as :func:`wrap_angle`, for kernels)."""
    return (a + math.pi) % TWO_PI - math.pi


@njit(cache=True, nogil=True)
def wrap_angle_upper(a: float) -> float:
    """One angle wrapped to (-pi, pi] (returned unchanged when already inside; Reeds-Shepp)."""
    if -math.pi < a <= math.pi:
        return a
    v = a - TWO_PI * math.ceil((a - math.pi) / TWO_PI)
    if v > math.pi:
        v -= TWO_PI
    elif v <= -math.pi:
        v += TWO_PI
    return v


def polygon_area(points: np.ndarray) -> float:
    """Signed area of a polygon ring (N, 2) by the shoelace formula, positive when counter-clockwise."""
    x, y = points[:, 0], points[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def point_segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    """Euclidean distance from point ``p`` to the segment ``a``-``b`` (2D arrays)."""
    ab = b - a
    t = float(np.clip(np.dot(p - a, ab) / max(float(np.dot(ab, ab)), 1e-18), 0.0, 1.0))
    return float(np.hypot(*(p - (a + t * ab))))


@njit(cache=True, nogil=True)
def covering_circles_clear(
    x: float, y: float, c: float, s: float, circles: np.ndarray, dist: np.ndarray, inv_res: float,
    resolution: float, move: float, turn: float,
) -> bool:
    """Quick accept: True when every covering circle (rows 1.. of ``circles``, vehicle frame
    (cx, cy, r), placed at local pose (x, y) with cos/sin of the heading ``c``/``s``) keeps clear
    of obstacles in the distance transform ``dist`` by a cell diagonal, grown by how far the
    circle's centre may travel: ``move`` plus its distance from the reference point times ``turn``
    (0, 0 for a single pose). False when any circle may touch an obstacle or leaves the grid."""
    rows, cols = dist.shape
    for i in range(1, circles.shape[0]):
        ox = x + c * circles[i, 0] - s * circles[i, 1]
        oy = y + s * circles[i, 0] + c * circles[i, 1]
        orow = int(math.floor(oy * inv_res))
        ocol = int(math.floor(ox * inv_res))
        margin = circles[i, 2]
        if turn != 0.0 or move != 0.0:
            margin = margin + (move + math.hypot(circles[i, 0], circles[i, 1]) * turn)
        if not (0 <= orow < rows and 0 <= ocol < cols) or dist[orow, ocol] - SQRT2 * resolution <= margin:
            return False
    return True
