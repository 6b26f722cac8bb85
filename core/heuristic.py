"""Obstacle-aware 2D distance-to-goal field on a grid aligned with the search lattice (numba, Dial's algorithm).

The field is computed for the centre of the footprint's inscribed circle: a lattice cell is
traversable when that circle could fit somewhere in it, so the field never cuts through a gap
the vehicle cannot pass and a goal walled off from the start is proven unreachable.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def lattice_traversable(
    dist: np.ndarray, resolution: float, lattice: float, nx: int, ny: int, threshold: float
) -> np.ndarray:
    """uint8 (ny, nx): 1 where some fine cell inside the lattice cell has clearance >= threshold."""
    rows, cols = dist.shape
    out = np.zeros((ny, nx), dtype=np.uint8)
    for r in range(rows):
        iy = int((r + 0.5) * resolution / lattice)
        if iy >= ny:
            continue
        for c in range(cols):
            if dist[r, c] >= threshold:
                ix = int((c + 0.5) * resolution / lattice)
                if ix < nx:
                    out[iy, ix] = 1
    return out


@njit(cache=True, nogil=True)
def distance_field(traversable: np.ndarray, goal_ix: int, goal_iy: int, lattice: float) -> np.ndarray:
    """8-connected shortest distances (m) from the goal cell over traversable cells, inf elsewhere.

    Dial's bucket queue over integer costs 5 (straight) and 7 (diagonal) in units of lattice / 5:
    linear time, and 7/5 under-estimates sqrt(2) by 1 %, so the field stays a lower bound."""
    ny, nx = traversable.shape
    n = ny * nx
    big = np.int32(2**31 - 1)
    dist = np.full(n, big, dtype=np.int32)
    field = np.full((ny, nx), np.inf)
    if goal_ix < 0 or goal_iy < 0 or goal_ix >= nx or goal_iy >= ny:
        return field
    n_buckets = 8  # > the largest edge cost, a power of two
    cap = 1024
    buckets = np.empty((n_buckets, cap), dtype=np.int32)
    counts = np.zeros(n_buckets, dtype=np.int64)
    start = goal_iy * nx + goal_ix
    dist[start] = 0
    buckets[0, 0] = start
    counts[0] = 1
    pending = 1
    current = 0
    while pending > 0:
        b = current & (n_buckets - 1)
        while counts[b] > 0:
            counts[b] -= 1
            pending -= 1
            idx = buckets[b, counts[b]]
            if dist[idx] != current:
                continue
            iy = idx // nx
            ix = idx - iy * nx
            for dy in range(-1, 2):
                y2 = iy + dy
                if y2 < 0 or y2 >= ny:
                    continue
                for dx in range(-1, 2):
                    if dx == 0 and dy == 0:
                        continue
                    x2 = ix + dx
                    if x2 < 0 or x2 >= nx or traversable[y2, x2] == 0:
                        continue
                    nd = current + (7 if dx != 0 and dy != 0 else 5)
                    j = y2 * nx + x2
                    if nd < dist[j]:
                        dist[j] = nd
                        nb = nd & (n_buckets - 1)
                        if counts[nb] == buckets.shape[1]:
                            grown = np.empty((n_buckets, 2 * buckets.shape[1]), dtype=np.int32)
                            grown[:, : buckets.shape[1]] = buckets
                            buckets = grown
                        buckets[nb, counts[nb]] = j
                        counts[nb] += 1
                        pending += 1
        current += 1
    unit = lattice / 5.0
    for iy in range(ny):
        for ix in range(nx):
            d = dist[iy * nx + ix]
            if d != big:
                field[iy, ix] = d * unit
    return field


@dataclass(frozen=True)
class HeuristicField:
    """Distances (m) from every field cell (``lattice`` m wide) to the goal for the inscribed-circle centre.

    Reusable by every search towards the same goal pose on the same checker and lattice."""

    goal: tuple[float, float, float]
    lattice: float
    values: np.ndarray

    def at(self, x_local: float, y_local: float) -> float:
        """Field value at a local-frame point (inf outside the lattice or unreachable)."""
        ix, iy = int(x_local // self.lattice), int(y_local // self.lattice)
        ny, nx = self.values.shape
        if 0 <= ix < nx and 0 <= iy < ny:
            return float(self.values[iy, ix])
        return math.inf
