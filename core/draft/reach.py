"""Which too-narrow passages matter: the floor the vehicle can stand on (cells with room for its
width) falls into connected regions; every free cell belongs to the region nearest to it along
the free space (a geodesic flood from all regions at once). A narrow passage whose cells belong to
two or more regions is where those regions meet: the only link between them, which the vehicle
cannot use. A narrow passage inside one region's share (a dead-end sliver, a slot beside open
floor) disconnects nothing.

Grid indices as elsewhere in the drafter: row 0 = lowest y, 4-connected."""

from __future__ import annotations

import numpy as np
from numba import njit

from .passages import Passage


@njit(cache=True)
def label_regions(mask: np.ndarray) -> tuple[np.ndarray, int]:
    """4-connected components of ``mask``: labels (-1 outside ``mask``, else 0..n-1) and n."""
    rows, cols = mask.shape
    labels = np.full((rows, cols), -1, dtype=np.int64)
    stack = np.empty((rows * cols, 2), dtype=np.int64)
    n = 0
    for r in range(rows):
        for c in range(cols):
            if not mask[r, c] or labels[r, c] >= 0:
                continue
            top = 0
            stack[0, 0], stack[0, 1] = r, c
            labels[r, c] = n
            while top >= 0:
                rr, cc = stack[top, 0], stack[top, 1]
                top -= 1
                for k in range(4):
                    r2 = rr + (1 if k == 0 else -1 if k == 1 else 0)
                    c2 = cc + (1 if k == 2 else -1 if k == 3 else 0)
                    if 0 <= r2 < rows and 0 <= c2 < cols and mask[r2, c2] and labels[r2, c2] < 0:
                        labels[r2, c2] = n
                        top += 1
                        stack[top, 0], stack[top, 1] = r2, c2
            n += 1
    return labels, n


@njit(cache=True)
def nearest_region(free: np.ndarray, seeds: np.ndarray) -> np.ndarray:
    """For every cell of ``free``, the label of ``seeds`` (>= 0 = a region) reached first by a
    breadth-first flood through ``free`` from all seeds at once; -1 where no region is reachable."""
    rows, cols = free.shape
    owner = np.full((rows, cols), -1, dtype=np.int64)
    queue = np.empty((rows * cols, 2), dtype=np.int64)
    head = tail = 0
    for r in range(rows):
        for c in range(cols):
            if seeds[r, c] >= 0 and free[r, c]:
                owner[r, c] = seeds[r, c]
                queue[tail, 0], queue[tail, 1] = r, c
                tail += 1
    while head < tail:
        rr, cc = queue[head, 0], queue[head, 1]
        head += 1
        for k in range(4):
            r2 = rr + (1 if k == 0 else -1 if k == 1 else 0)
            c2 = cc + (1 if k == 2 else -1 if k == 3 else 0)
            if 0 <= r2 < rows and 0 <= c2 < cols and free[r2, c2] and owner[r2, c2] < 0:
                owner[r2, c2] = owner[rr, cc]
                queue[tail, 0], queue[tail, 1] = r2, c2
                tail += 1
    return owner


def standing_regions(clearance: np.ndarray, free: np.ndarray, min_clearance: float, min_extent: int) -> np.ndarray:
    """Labels of the regions the vehicle can stand in: connected cells of ``free`` whose
    ``clearance`` (m to the nearest obstacle centre) is at least ``min_clearance``, kept when their
    bounding box spans at least ``min_extent`` cells along one axis (room for the vehicle's length);
    -1 elsewhere. Labels are renumbered 0..n-1."""
    labels, n = label_regions(free & (clearance >= min_clearance))
    if n == 0:
        return labels
    rr, cc = np.nonzero(labels >= 0)
    lab = labels[rr, cc]
    rmin = np.full(n, np.iinfo(np.int64).max)
    rmax = np.full(n, -1)
    cmin, cmax = rmin.copy(), rmax.copy()
    np.minimum.at(rmin, lab, rr)
    np.maximum.at(rmax, lab, rr)
    np.minimum.at(cmin, lab, cc)
    np.maximum.at(cmax, lab, cc)
    keep = np.maximum(rmax - rmin, cmax - cmin) + 1 >= min_extent
    remap = np.full(n + 1, -1, dtype=np.int64)
    remap[:-1][keep] = np.arange(int(keep.sum()))
    return remap[labels]  # label -1 indexes the last entry (-1)


def linking_passages(free: np.ndarray, regions: np.ndarray, narrow: list[Passage]) -> list[tuple[Passage, list[int]]]:
    """The narrow passages where two or more ``regions`` meet, each with the regions it links
    (sorted); a passage owned by one region (or none) is left out."""
    owner = nearest_region(free, regions)
    out = []
    for p in narrow:
        r0, r1 = max(p.r0 - 1, 0), min(p.r1 + 1, free.shape[0])
        c0, c1 = max(p.c0 - 1, 0), min(p.c1 + 1, free.shape[1])
        found = np.unique(owner[r0:r1, c0:c1])
        found = found[found >= 0]
        if len(found) >= 2:
            out.append((p, found.tolist()))
    return out
