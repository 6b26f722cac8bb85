"""The search heuristic: the larger of the obstacle-aware 2D field (at the inscribed-circle
centre) and the obstacle-free Reeds-Shepp length (within ``lookup_table_size``, else the
straight-line distance), times ``heuristic_weight``. The field knows the gear: where the goal
lies behind the vehicle (the field falls behind it and rises ahead), the rest of the way is
driven in reverse or after a turn, so the field is raised towards ``reverse_penalty`` times
itself (``gear_heuristic`` of the way). In a 1 m corridor the vehicle cannot turn round, and a
gear-blind field makes reversing look free of cost growth (f stays flat), so the search floods."""

from __future__ import annotations

import math

from numba import njit

from ..field_search import field_value
from ..reeds_shepp import rs_distance


@njit(cache=True, nogil=True)  # a call, not inlined: the search kernel calls it twice (compile time)
def heuristic_cost(x, y, th, gx, gy, gt, field, kp) -> float:
    """Estimated cost from local pose (x, y, th) to the goal (gx, gy, gt); inf when the 2D field
    (a ``field_search.FieldState``, expanded here as far as needed) says the goal cannot be reached from here."""
    cell = kp.field_cell
    cx = x + math.cos(th) * kp.inscribed_x - math.sin(th) * kp.inscribed_y
    cy = y + math.sin(th) * kp.inscribed_x + math.cos(th) * kp.inscribed_y
    h2 = _field_at(field, int(cx / cell), int(cy / cell))
    if h2 == math.inf:
        return math.inf
    if kp.gear_heuristic > 0.0 and h2 > 0.0:
        h2 *= _gear_factor(cx, cy, th, h2, field, kp)
    d = math.hypot(gx - x, gy - y)
    if d < kp.lookup_table_size:
        hrs = rs_distance(x, y, th, gx, gy, gt, kp.radius)
        return kp.heuristic_weight * max(h2, hrs)
    return kp.heuristic_weight * max(h2, d)


@njit(cache=True, nogil=True, inline="always")
def _gear_factor(cx, cy, th, h2, field, kp) -> float:
    """1 + (reverse_penalty - 1) x gear_heuristic when the field rises ahead of the vehicle and
    falls behind it (the goal lies behind), else 1. Probes the field one cell ahead of and behind
    the inscribed-circle centre (cx, cy); in a reversed search (``kp.time_sign`` -1) "ahead" is
    behind the vehicle (it drives each motion the other way)."""
    cell = kp.field_cell * kp.time_sign  # a reversed search: the vehicle's front points the other way in time
    dx = math.cos(th) * cell
    dy = math.sin(th) * cell
    cell = kp.field_cell
    ahead = _probe(field, cx + dx, cy + dy, cell)
    behind = _probe(field, cx - dx, cy - dy, cell)
    if behind < h2 and (ahead == math.inf or ahead > h2):
        return 1.0 + (kp.reverse_penalty - 1.0) * kp.gear_heuristic
    return 1.0


@njit(cache=True, nogil=True, inline="always")
def _probe(field, px, py, cell) -> float:
    """The field at local point (px, py) (inf outside the lattice), as the whole-map array read
    it: int() truncates towards zero, so a point less than a cell left of or below the lattice
    reads its first column or row."""
    return _field_at(field, int(px / cell), int(py / cell))


@njit(cache=True, nogil=True, inline="always")
def _field_at(field, ix, iy) -> float:
    """The field at cell (ix, iy): its known value as the whole-map array held it, else
    ``field_search.field_value`` (expands the backward search; inf outside the lattice)."""
    values = field.values
    ny, nx = values.shape
    if 0 <= ix < nx and 0 <= iy < ny:
        v = values[iy, ix]
        if v != 0.0:
            return v
    return field_value(field, ix, iy)
