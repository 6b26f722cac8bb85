"""Exact clipping of huge obstacles to a grid, before any float rasterisation or integer conversion.

A float is an exact rational, so a shape given with coordinates up to 1e308 has one exact meaning.
Shapes whose grid-local coordinates exceed :data:`HUGE_CELLS` are handled here in exact rational
arithmetic (``fractions.Fraction`` and Python integers, which cannot overflow): a polygon is clipped
to a window one cell larger than the grid on every side and comes back as float vertices of grid
size; a disc comes back as the column span it covers in each grid row. Smaller shapes stay on the
fast float64 rasteriser in grid_map.py, whose rounding error at that size (< 1e-9 cells) is inside
its conservative growth.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

HUGE_CELLS = 2.0**20  # |local coordinate| or radius (cells) above which a shape is clipped exactly
WINDOW_MARGIN = 1  # cells the polygon clip window extends beyond the grid on every side


@dataclass(frozen=True)
class ExactFrame:
    """The world -> grid-cell transform of a GridMap as exact rationals (the float cos/sin of its yaw)."""

    origin_x: Fraction
    origin_y: Fraction
    cos: Fraction
    sin: Fraction
    resolution: Fraction

    @classmethod
    def of(cls, origin_x: float, origin_y: float, origin_yaw: float, resolution: float) -> ExactFrame:
        return cls(
            Fraction(origin_x),
            Fraction(origin_y),
            Fraction(math.cos(origin_yaw)),
            Fraction(math.sin(origin_yaw)),
            Fraction(resolution),
        )

    def to_cells(self, x: float, y: float) -> tuple[Fraction, Fraction]:
        """World point -> grid-local point in cell units, exactly."""
        dx, dy = Fraction(x) - self.origin_x, Fraction(y) - self.origin_y
        return (
            (self.cos * dx + self.sin * dy) / self.resolution,
            (self.cos * dy - self.sin * dx) / self.resolution,
        )


def _clip_half_plane(
    points: list[tuple[Fraction, Fraction]], axis: int, bound: Fraction, keep_below: bool
) -> list[tuple[Fraction, Fraction]]:
    """Sutherland-Hodgman against one axis-aligned half-plane (boundary kept). It preserves the
    even-odd fill of every point strictly inside the half-plane, for any (also non-simple) polygon."""

    def inside(p: tuple[Fraction, Fraction]) -> bool:
        return p[axis] <= bound if keep_below else p[axis] >= bound

    out: list[tuple[Fraction, Fraction]] = []
    n = len(points)
    for i in range(n):
        p, q = points[i], points[(i + 1) % n]
        p_in, q_in = inside(p), inside(q)
        if p_in:
            out.append(p)
        if p_in != q_in:
            t = (bound - p[axis]) / (q[axis] - p[axis])
            other = p[1 - axis] + t * (q[1 - axis] - p[1 - axis])
            out.append((bound, other) if axis == 0 else (other, bound))
    return out


def clip_polygon(frame: ExactFrame, polygon: np.ndarray, rows: int, cols: int) -> np.ndarray:
    """World polygon (N, 2) -> float64 (M, 2) vertices in cell units of its part inside the grid
    window grown by WINDOW_MARGIN cells; (0, 2) when it does not reach the window. The even-odd fill
    and the edges inside the grid are those of the input polygon (up to rounding of grid-size values)."""
    points = [frame.to_cells(float(x), float(y)) for x, y in polygon]
    low, m = Fraction(-WINDOW_MARGIN), WINDOW_MARGIN
    sides = ((0, low, False), (0, Fraction(cols + m), True), (1, low, False), (1, Fraction(rows + m), True))
    for axis, bound, keep_below in sides:
        points = _clip_half_plane(points, axis, bound, keep_below)
        if not points:
            return np.zeros((0, 2), dtype=np.float64)
    if len(points) < 3:  # a point or a segment on the window's edge: outside the grid
        return np.zeros((0, 2), dtype=np.float64)
    return np.array([[float(x), float(y)] for x, y in points], dtype=np.float64)


def disc_row_spans(
    frame: ExactFrame, x: float, y: float, radius: float, grow: float, rows: int, cols: int
) -> list[tuple[int, int, int]]:
    """(row, first col, last col) of the cells whose closed square meets the world disc grown by
    ``grow`` cells, computed exactly (integer square roots rounded up: conservative by < 1e-300 cells)."""
    cx, cy = frame.to_cells(x, y)
    r = Fraction(radius) / frame.resolution + Fraction(grow)
    den = math.lcm(cx.denominator, cy.denominator, r.denominator)
    big_x, big_y, big_r = (v.numerator * (den // v.denominator) for v in (cx, cy, r))
    r0 = max(0, (big_y - big_r) // den)
    r1 = min(rows - 1, (big_y + big_r) // den)
    if r0 > r1 or (big_x + big_r) // den < 0 or (big_x - big_r) // den > cols - 1:
        return []
    corners = ((cx_ * den - big_x) ** 2 + (cy_ * den - big_y) ** 2 for cx_ in (0, cols) for cy_ in (0, rows))
    if all(d2 <= big_r * big_r for d2 in corners):  # the disc holds the whole grid
        return [(row, 0, cols - 1) for row in range(rows)]
    spans = []
    for row in range(r0, r1 + 1):
        dy = max(0, row * den - big_y, big_y - (row + 1) * den)
        h2 = (big_r - dy) * (big_r + dy)
        if h2 < 0:
            continue
        half = math.isqrt(h2)
        if half * half < h2:
            half += 1
        c0 = max(0, (big_x - half) // den)
        c1 = min(cols - 1, (big_x + half) // den)
        if c0 <= c1:
            spans.append((row, c0, c1))
    return spans
