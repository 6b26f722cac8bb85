"""A cell index of the zones for ``Plant.areas_at``: the answer of every cell no zone edge
crosses, decided once per plant by the even-odd rule at the cell's centre."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..zones import points_in_rings

#: at most this many index cells (a cell is at least MIN_CELL m wide)
MAX_CELLS = 1 << 16
MIN_CELL = 0.05
UNDECIDED = -1  # a zone edge crosses the cell (or zones overlap in it): the exact test decides
NO_ZONE = -2


@dataclass(frozen=True)
class ZoneIndex:
    """``cells[row, col]``: the index of the one zone holding the whole cell, NO_ZONE, or
    UNDECIDED. Cell (row, col) is the half-open square from (x0 + col * cell, y0 + row * cell)."""

    count: int  # zones indexed (the plant's zone count when built)
    x0: float
    y0: float
    cell: float
    cells: np.ndarray
    ids: tuple[str, ...]

    def decided(self, x: float, y: float) -> list[str] | None:
        """The zones at a point when its cell decides them ([] or [id]), else None."""
        col = math.floor((x - self.x0) / self.cell)
        row = math.floor((y - self.y0) / self.cell)
        rows, cols = self.cells.shape
        if not (0 <= row < rows and 0 <= col < cols):
            return None
        k = int(self.cells[row, col])
        if k >= 0:
            return [self.ids[k]]
        return [] if k == NO_ZONE else None


def build_zone_index(entries: list, bounds: np.ndarray) -> ZoneIndex:
    """The index of ``entries`` (``(id, kind, bounds, rings)`` as ``areas_at`` keeps them) over
    their joint bounds. A cell no ring edge's bounding box touches has one answer everywhere
    (a point in it could only change sides by crossing an edge): the even-odd test of its centre."""
    ids = tuple(e[0] for e in entries)
    if not entries:
        return ZoneIndex(0, 0.0, 0.0, 1.0, np.full((0, 0), UNDECIDED, dtype=np.int32), ids)
    x0, y0 = float(bounds[:, 0].min()), float(bounds[:, 1].min())
    width, height = float(bounds[:, 2].max()) - x0, float(bounds[:, 3].max()) - y0
    cell = max(MIN_CELL, math.sqrt(max(width * height, 1e-12) / MAX_CELLS))
    cols, rows = int(width / cell) + 1, int(height / cell) + 1
    inside_count = np.zeros((rows, cols), dtype=np.int32)
    holder = np.full((rows, cols), NO_ZONE, dtype=np.int32)
    crossed = np.zeros((rows, cols), dtype=bool)

    def span(lo: float, hi: float, origin: float, size: int) -> tuple[int, int]:
        a = min(max(math.floor((lo - origin) / cell), 0), size - 1)
        b = min(max(math.floor((hi - origin) / cell), 0), size - 1)
        return a, b

    for k, (_, _, (bx0, by0, bx1, by1), rings) in enumerate(entries):
        c0, c1 = span(bx0, bx1, x0, cols)
        r0, r1 = span(by0, by1, y0, rows)
        xs = x0 + (np.arange(c0, c1 + 1) + 0.5) * cell
        ys = y0 + (np.arange(r0, r1 + 1) + 0.5) * cell
        gx, gy = np.meshgrid(xs, ys)
        arrays = [np.asarray(r, dtype=np.float64) for r in rings]
        inside = points_in_rings(np.column_stack((gx.ravel(), gy.ravel())), arrays).reshape(gx.shape)
        inside_count[r0 : r1 + 1, c0 : c1 + 1] += inside
        block = holder[r0 : r1 + 1, c0 : c1 + 1]
        block[inside] = k
        for ring in arrays:
            for (ax, ay), (bx, by) in zip(ring.tolist(), np.roll(ring, -1, axis=0).tolist(), strict=True):
                e0, e1 = span(min(ax, bx), max(ax, bx), x0, cols)
                f0, f1 = span(min(ay, by), max(ay, by), y0, rows)
                crossed[f0 : f1 + 1, e0 : e1 + 1] = True
    cells = np.where(crossed | (inside_count > 1), UNDECIDED, np.where(inside_count == 1, holder, NO_ZONE))
    return ZoneIndex(len(entries), x0, y0, cell, cells.astype(np.int32), ids)
