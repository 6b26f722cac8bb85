"""The search heuristic: the larger of the obstacle-aware 2D field (at the inscribed-circle
centre) and the obstacle-free Reeds-Shepp length (within ``lookup_table_size``, else the
straight-line distance), times ``heuristic_weight``."""

from __future__ import annotations

import math

from numba import njit

from ..reeds_shepp import rs_distance


@njit(cache=True, nogil=True)
def heuristic_cost(x, y, th, gx, gy, gt, field, kp) -> float:
    """Estimated cost from local pose (x, y, th) to the goal (gx, gy, gt); inf when the 2D field
    says the goal cannot be reached from here."""
    cell = kp.field_cell
    ny, nx = field.shape
    cx = x + math.cos(th) * kp.inscribed_x - math.sin(th) * kp.inscribed_y
    cy = y + math.sin(th) * kp.inscribed_x + math.cos(th) * kp.inscribed_y
    ix = int(cx / cell)
    iy = int(cy / cell)
    if ix < 0 or iy < 0 or ix >= nx or iy >= ny:
        return math.inf
    h2 = field[iy, ix]
    if h2 == math.inf:
        return math.inf
    d = math.hypot(gx - x, gy - y)
    if d < kp.lookup_table_size:
        hrs = rs_distance(x, y, th, gx, gy, gt, kp.radius)
        return kp.heuristic_weight * max(h2, hrs)
    return kp.heuristic_weight * max(h2, d)
