"""Corridor detection: straight, axis-aligned passages of the grid that are narrow for the vehicle
(free width between ``min_width`` and ``max_width``) and longer than wide.

A horizontal passage is a band of rows ``[r0, r1)`` over columns ``[c0, c1)`` whose every column has
exactly that vertical free run (within ``tolerance`` cells; the band kept is the part free in all
columns); vertical passages likewise on the transposed grid. Grid indices: row 0 = lowest y."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Passage:
    """A corridor rectangle in cells: rows ``[r0, r1)``, columns ``[c0, c1)``; ``horizontal``
    when it runs along the columns (x)."""

    r0: int
    r1: int
    c0: int
    c1: int
    horizontal: bool

    @property
    def width_cells(self) -> int:
        return self.r1 - self.r0 if self.horizontal else self.c1 - self.c0

    @property
    def length_cells(self) -> int:
        return self.c1 - self.c0 if self.horizontal else self.r1 - self.r0

    def overlaps(self, other: Passage) -> bool:
        return self.r0 < other.r1 and other.r0 < self.r1 and self.c0 < other.c1 and other.c0 < self.c1


def free_runs(line: np.ndarray) -> list[tuple[int, int]]:
    """Runs ``[a, b)`` of True in a 1-D boolean array."""
    padded = np.concatenate(([False], line, [False])).astype(np.int8)
    d = np.diff(padded)
    return list(zip(np.flatnonzero(d == 1).tolist(), np.flatnonzero(d == -1).tolist(), strict=True))


def _bands(free: np.ndarray, lo: int, hi: int, min_len: int, tolerance: int) -> list[tuple[int, int, int, int]]:
    """Bands ``(r0, r1, c0, c1)`` of ``free`` (rows x cols): in each column of ``[c0, c1)`` the free run
    through the band has a length in ``[lo, hi]`` cells and ends within ``tolerance`` of ``r0``/``r1``."""
    rows, cols = free.shape
    out = []
    open_groups: list[list[int]] = []  # [r0, r1, c0, ref_r0, ref_r1]
    for c in range(cols + 1):
        runs = [] if c == cols else [(a, b) for a, b in free_runs(free[:, c]) if lo <= b - a <= hi]
        still = []
        used = set()
        for g in open_groups:
            match = None
            for i, (a, b) in enumerate(runs):
                if i not in used and abs(a - g[3]) <= tolerance and abs(b - g[4]) <= tolerance:
                    match = i
                    break
            if match is None:
                if c - g[2] >= min_len and g[1] - g[0] >= lo:
                    out.append((g[0], g[1], g[2], c))
                continue
            used.add(match)
            a, b = runs[match]
            g[0], g[1] = max(g[0], a), min(g[1], b)
            still.append(g)
        for i, (a, b) in enumerate(runs):
            if i not in used:
                still.append([a, b, c, a, b])
        open_groups = still
    return out


def find_passages(
    free: np.ndarray, resolution: float, min_width: float, max_width: float, tolerance: int = 1
) -> list[Passage]:
    """Horizontal and vertical passages of the boolean ``free`` grid (rows, cols), longest first,
    with overlaps removed (a passage overlapping a longer one is trimmed at that end or dropped)."""
    lo = max(1, int(np.ceil(min_width / resolution - 1e-9)))
    hi = int(np.floor(max_width / resolution + 1e-9))
    found: list[Passage] = []
    for r0, r1, c0, c1 in _bands(free, lo, hi, 1, tolerance):
        found.append(Passage(r0, r1, c0, c1, True))
    for c0, c1, r0, r1 in _bands(free.T, lo, hi, 1, tolerance):
        found.append(Passage(r0, r1, c0, c1, False))
    found = [p for p in found if p.length_cells >= 2 * p.width_cells]
    found.sort(key=lambda p: (-p.length_cells, p.r0, p.c0, p.horizontal))
    kept: list[Passage] = []
    for p in found:
        for q in kept:
            if p.overlaps(q):
                p = _trim(p, q)
                if p is None:
                    break
        if p is not None and p.length_cells >= 2 * p.width_cells:
            kept.append(p)
    return kept


def _trim(p: Passage, q: Passage) -> Passage | None:
    """``p`` without its overlap with ``q`` (cut at the end where they overlap), or None."""
    if p.horizontal:
        left = Passage(p.r0, p.r1, p.c0, min(p.c1, q.c0), True)
        right = Passage(p.r0, p.r1, max(p.c0, q.c1), p.c1, True)
    else:
        left = Passage(p.r0, min(p.r1, q.r0), p.c0, p.c1, False)
        right = Passage(max(p.r0, q.r1), p.r1, p.c0, p.c1, False)
    best = max((s for s in (left, right) if s.length_cells > 0), key=lambda s: s.length_cells, default=None)
    return best
