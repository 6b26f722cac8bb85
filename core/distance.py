"""Euclidean distance transform of an obstacle grid (numba)."""

from __future__ import annotations

import numpy as np
from numba import njit

_INF = 1e20


@njit(cache=True, nogil=True)
def _edt_1d(f: np.ndarray, n: int, d: np.ndarray, v: np.ndarray, z: np.ndarray) -> None:
    """Squared distance transform of a sampled function (lower envelope of parabolas)."""
    k = 0
    v[0] = 0
    z[0] = -_INF
    z[1] = _INF
    for q in range(1, n):
        s = ((f[q] + q * q) - (f[v[k]] + v[k] * v[k])) / (2.0 * q - 2.0 * v[k])
        while s <= z[k]:
            k -= 1
            s = ((f[q] + q * q) - (f[v[k]] + v[k] * v[k])) / (2.0 * q - 2.0 * v[k])
        k += 1
        v[k] = q
        z[k] = s
        z[k + 1] = _INF
    k = 0
    for q in range(n):
        while z[k + 1] < q:
            k += 1
        d[q] = (q - v[k]) * (q - v[k]) + f[v[k]]


@njit(cache=True, nogil=True)
def obstacle_distance(occupied: np.ndarray, resolution: float) -> np.ndarray:
    """Distance in metres from each cell centre to the nearest occupied cell centre, where the
    ring of cells just outside the grid counts as occupied (so the map border is an obstacle).
    Occupied cells get 0."""
    rows, cols = occupied.shape
    pr, pc = rows + 2, cols + 2
    grid = np.empty((pr, pc))
    for r in range(pr):
        for c in range(pc):
            if r == 0 or c == 0 or r == pr - 1 or c == pc - 1 or occupied[r - 1, c - 1] != 0:
                grid[r, c] = 0.0
            else:
                grid[r, c] = _INF
    n = max(pr, pc)
    f = np.empty(n)
    d = np.empty(n)
    v = np.empty(n, dtype=np.int64)
    z = np.empty(n + 1)
    for c in range(pc):
        for r in range(pr):
            f[r] = grid[r, c]
        _edt_1d(f, pr, d, v, z)
        for r in range(pr):
            grid[r, c] = d[r]
    for r in range(pr):
        for c in range(pc):
            f[c] = grid[r, c]
        _edt_1d(f, pc, d, v, z)
        for c in range(pc):
            grid[r, c] = d[c]
    out = np.empty((rows, cols))
    for r in range(rows):
        for c in range(cols):
            out[r, c] = np.sqrt(grid[r + 1, c + 1]) * resolution
    return out
