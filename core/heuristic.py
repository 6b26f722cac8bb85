"""Obstacle-aware 2D distance-to-goal field on the search lattice (numba Dijkstra).

The field is computed for the centre of the footprint's inscribed circle: a lattice cell is
traversable when that circle could fit somewhere in it, so the field never cuts through a gap
the vehicle cannot pass and a goal walled off from the start is proven unreachable.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from .heap import heap_pop, heap_push

UNREACHABLE = np.inf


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
    """8-connected Dijkstra distances (m) from the goal cell over traversable cells; inf elsewhere."""
    ny, nx = traversable.shape
    field = np.full((ny, nx), np.inf)
    if goal_ix < 0 or goal_iy < 0 or goal_ix >= nx or goal_iy >= ny:
        return field
    keys = np.empty(1024)
    items = np.empty(1024, dtype=np.int64)
    size = 0
    field[goal_iy, goal_ix] = 0.0
    keys, items, size = heap_push(keys, items, size, 0.0, goal_iy * nx + goal_ix)
    diag = lattice * math.sqrt(2.0)
    while size > 0:
        d, idx, size = heap_pop(keys, items, size)
        iy = idx // nx
        ix = idx - iy * nx
        if d > field[iy, ix]:
            continue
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
                nd = d + (diag if dx != 0 and dy != 0 else lattice)
                if nd < field[y2, x2]:
                    field[y2, x2] = nd
                    keys, items, size = heap_push(keys, items, size, nd, y2 * nx + x2)
    return field


@dataclass(frozen=True)
class HeuristicField:
    """Distances (m) from every lattice cell to the goal for the inscribed-circle centre.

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
