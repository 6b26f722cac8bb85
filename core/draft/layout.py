"""Zone layout of a draft: passages become corridors, the rest of the free space is cut into
maximal rectangles (junctions where they are small, machine areas where they are large), and
zones that touch get a contact (the run of cells along their shared edge).

Everything here is in cells of the detection grid (row 0 = lowest y); ``ZoneBox.world`` converts."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from .passages import Passage

PASSAGE, JUNCTION, AREA = "passage", "junction", "area"


@dataclass
class ZoneBox:
    """A draft zone: rows ``[r0, r1)``, columns ``[c0, c1)``; ``role`` passage / junction / area;
    ``horizontal`` = the axis lanes run along (a passage's length, a junction's longer side);
    ``parts`` = the rectangles of a merged machine area (then the rows and columns are their bounds)."""

    index: int
    role: str
    r0: int
    r1: int
    c0: int
    c1: int
    horizontal: bool
    id: str = ""
    #: a merged machine area (core/draft/merge.py): its rectangles (r0, r1, c0, c1); the box is their bounds
    parts: list[tuple[int, int, int, int]] | None = None

    @property
    def kind(self) -> str:
        return "machine_area" if self.role == AREA else "corridor"


@dataclass(frozen=True)
class Contact:
    """Zones ``a`` and ``b`` touch along one edge of ``a``: ``side`` of ``a`` ('E', 'W', 'N', 'S'),
    the shared cells run from ``lo`` to ``hi`` (cell edges, along the edge) at the edge line ``at``."""

    a: int
    b: int
    side: str
    at: int
    lo: int
    hi: int


@njit(cache=True)
def _cover(mask: np.ndarray, labels: np.ndarray, first: int) -> np.ndarray:
    """Greedy maximal rectangles over ``mask``: from the lowest-left uncovered cell, extend right,
    then up while the whole row span is uncovered. Writes labels; returns (n, 4) r0, r1, c0, c1."""
    rows, cols = mask.shape
    out = np.empty((rows * cols // 2 + 1, 4), dtype=np.int64)
    n = 0
    for r in range(rows):
        for c in range(cols):
            if not mask[r, c] or labels[r, c] >= 0:
                continue
            c1 = c
            while c1 < cols and mask[r, c1] and labels[r, c1] < 0:
                c1 += 1
            r1 = r + 1
            while r1 < rows:
                ok = True
                for k in range(c, c1):
                    if not mask[r1, k] or labels[r1, k] >= 0:
                        ok = False
                        break
                if not ok:
                    break
                r1 += 1
            for rr in range(r, r1):
                for k in range(c, c1):
                    labels[rr, k] = first + n
            out[n, 0], out[n, 1], out[n, 2], out[n, 3] = r, r1, c, c1
            n += 1
    return out[:n]


def layout_zones(free: np.ndarray, passages: list[Passage], area_min_cells: int) -> tuple[list[ZoneBox], np.ndarray]:
    """Zones for the free cells: the passages, then rectangles over the rest (a rectangle whose
    both sides are at least ``area_min_cells`` is a machine area, else a junction). Returns the
    zones and the label grid (zone index per cell, -1 = obstacle)."""
    labels = np.full(free.shape, -1, dtype=np.int64)
    zones: list[ZoneBox] = []
    for p in passages:
        labels[p.r0 : p.r1, p.c0 : p.c1] = len(zones)
        zones.append(ZoneBox(len(zones), PASSAGE, p.r0, p.r1, p.c0, p.c1, p.horizontal))
    rest = _cover(free & (labels < 0), labels, len(zones))
    for r0, r1, c0, c1 in rest.tolist():
        h, w = r1 - r0, c1 - c0
        role = AREA if min(h, w) >= area_min_cells else JUNCTION
        zones.append(ZoneBox(len(zones), role, r0, r1, c0, c1, w >= h))
    return zones, labels


def find_contacts(labels: np.ndarray) -> list[Contact]:
    """Every pair of zones with edge-adjacent cells, one Contact per zone and side per contiguous run."""
    runs: dict[tuple[int, int, str, int], list[int]] = {}
    # east/west neighbours: cell (r, c) | (r, c + 1)
    a, b = labels[:, :-1], labels[:, 1:]
    rr, cc = np.nonzero((a >= 0) & (b >= 0) & (a != b))
    for r, c in zip(rr.tolist(), cc.tolist(), strict=True):
        za, zb = int(a[r, c]), int(b[r, c])
        runs.setdefault((za, zb, "E", c + 1), []).append(r)
        runs.setdefault((zb, za, "W", c + 1), []).append(r)
    a, b = labels[:-1, :], labels[1:, :]
    rr, cc = np.nonzero((a >= 0) & (b >= 0) & (a != b))
    for r, c in zip(rr.tolist(), cc.tolist(), strict=True):
        za, zb = int(a[r, c]), int(b[r, c])
        runs.setdefault((za, zb, "N", r + 1), []).append(c)
        runs.setdefault((zb, za, "S", r + 1), []).append(c)
    out = []
    for (za, zb, side, at), cells in runs.items():
        cells.sort()
        start = prev = cells[0]
        for k in cells[1:] + [None]:
            if k is not None and k == prev + 1:
                prev = k
                continue
            out.append(Contact(za, zb, side, at, start, prev + 1))
            if k is not None:
                start = prev = k
    out.sort(key=lambda ct: (ct.a, ct.b, ct.side, ct.lo))
    return out


@njit(cache=True)
def small_components(mask: np.ndarray, max_cells: int) -> np.ndarray:
    """Cells of ``mask`` in 8-connected components of at most ``max_cells`` cells (specks)."""
    rows, cols = mask.shape
    seen = np.zeros((rows, cols), dtype=np.uint8)
    out = np.zeros((rows, cols), dtype=np.bool_)
    stack = np.empty((rows * cols, 2), dtype=np.int64)
    comp = np.empty((max_cells + 1, 2), dtype=np.int64)
    for r in range(rows):
        for c in range(cols):
            if not mask[r, c] or seen[r, c]:
                continue
            top = 0
            stack[0, 0], stack[0, 1] = r, c
            seen[r, c] = 1
            n = 0
            while top >= 0:
                rr, cc = stack[top, 0], stack[top, 1]
                top -= 1
                if n <= max_cells:
                    comp[n, 0], comp[n, 1] = rr, cc
                n += 1
                for dr in (-1, 0, 1):
                    for dc in (-1, 0, 1):
                        r2, c2 = rr + dr, cc + dc
                        if 0 <= r2 < rows and 0 <= c2 < cols and mask[r2, c2] and not seen[r2, c2]:
                            seen[r2, c2] = 1
                            top += 1
                            stack[top, 0], stack[top, 1] = r2, c2
            if n <= max_cells:
                for k in range(n):
                    out[comp[k, 0], comp[k, 1]] = True
    return out
