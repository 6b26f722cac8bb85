"""The 2D heuristic field as a resumable backward search (numba): a bucket-queue A* from the goal
cell over the field cells' weights (``heuristic.lattice_weights``), expanded only as far as the
cells the Hybrid A* search asks for (as Nav2 Smac's obstacle heuristic expands its backward
search on demand), so a new goal costs the area searched, not the map.

The backward search is aimed at its *focus*, the first cell asked (the start of the first search
towards this goal): a cell's bucket is its distance plus the octile distance from it to the focus
in the same integer units at the least weight (:func:`to_focus`), a consistent estimate, so a
cell taken from the queue holds its exact distance, as in plain Dial's, while the cells settled
before the focus is reached form an ellipse around the way between goal and focus, not a disc
of that radius round the goal. A field completed at once (``expand_all`` before any ask) has no
focus and runs as plain Dial's.

The state is a :class:`FieldState` of arrays. ``reached`` holds a cell's integer distance + 1
(0: not reached yet) and ``values`` a settled cell's value in metres (0.0: not known yet, and
the goal cell), so a fresh state is all zeros (:func:`zeroed`: pages the search never touches
are never written). A lookup reads ``values`` first, as it read the whole-map array
(``heuristics._field_at``), and calls :func:`field_value` only for a cell not known yet. A
A cell is settled once every bucket up to its key (distance + :func:`to_focus`) is processed
(``meta[CURRENT]`` > it); its value (m) is then exactly what the whole-map field
(``heuristic.distance_field``) holds there:
the same graph, the same integer costs (5 straight, 7 diagonal, times the smaller weight), the
same scaling. The open cells sit in doubly linked
bucket lists (``nxt``, ``prv``, ``head``; decrease-key unlinks), so the state never grows.

Not thread-safe: one thread expands a state at a time (``HeuristicField`` holds the lock).
"""

from __future__ import annotations

import math
import mmap
from typing import NamedTuple

import numpy as np
from numba import njit

# meta: bucket being processed, cells queued, bucket index mask, the focus cell (flat index; UNFOCUSED:
# none yet, NO_FOCUS: plain Dial's), the goal cell (flat index, -1 outside the grid)
CURRENT, PENDING, MASK, FOCUS, GOAL = 0, 1, 2, 3, 4
UNFOCUSED, NO_FOCUS = -2, -1
WEIGHT_SCALE = 4  # as heuristic.WEIGHT_SCALE (cell weights in units of 1 / WEIGHT_SCALE; the least is WEIGHT_SCALE)


ZEROED_MAP_BYTES = 1 << 18  # arrays this large come from their own anonymous mapping (see ``zeroed``)


def zeroed(shape, dtype) -> np.ndarray:
    """An all-zero array of which nothing is written yet: a large one is backed by its own private
    anonymous mapping (the kernel's zero pages, faulted in only where the search writes, unmapped
    when the array goes). ``np.zeros`` gives that only while glibc serves the size by mmap: once a
    freed field has raised its dynamic mmap threshold, calloc takes the next field from the heap
    and clears all of it (a whole-map pass per new goal, 0.4-0.8 ms on a 600 x 600 field)."""
    dtype = np.dtype(dtype)
    count = int(np.prod(shape))
    if count * dtype.itemsize < ZEROED_MAP_BYTES or not hasattr(mmap, "MAP_ANONYMOUS"):
        return np.zeros(shape, dtype)
    buf = mmap.mmap(-1, count * dtype.itemsize, flags=mmap.MAP_PRIVATE | mmap.MAP_ANONYMOUS)
    return np.frombuffer(buf, dtype=dtype, count=count).reshape(shape)


class FieldState(NamedTuple):
    """A resumable backward search towards one goal cell (see the module docstring)."""

    values: np.ndarray  # float64 (ny, nx): a settled cell's value (m) or inf, 0.0 = not known yet (and the goal)
    weights: np.ndarray  # uint16 (ny, nx) cell weights, 0 = not traversable (shared, read only)
    reached: np.ndarray  # int64 (ny * nx): integer distance + 1, 0 = not reached yet (empty once compacted)
    nxt: np.ndarray  # int32 (ny * nx) next open cell in its bucket (empty once the search is complete)
    prv: np.ndarray  # int32 (ny * nx) previous open cell in its bucket, -1 first
    head: np.ndarray  # int32 (n_buckets) first open cell of each bucket, -1 empty
    meta: np.ndarray  # int64 [CURRENT, PENDING, MASK, FOCUS, GOAL]
    unit: float  # metres per integer cost unit


def new_state(weights: np.ndarray, goal_ix: int, goal_iy: int, lattice: float, top: int | None = None) -> FieldState:
    """A backward search from field cell (goal_ix, goal_iy) of cells ``lattice`` m wide; nothing
    expanded yet, no focus yet (the first ask sets it). ``top``: the largest weight (``weights.max()``,
    a pass over the map when not given). A goal cell outside the grid gives a complete search that
    reached nothing. The arrays are ``zeroed`` or left empty: a new goal writes only the cells it reaches."""
    ny, nx = weights.shape
    n = ny * nx
    if top is None:
        top = int(weights.max()) if n else 0
    n_buckets = 8  # > the largest key step 7 * top + 7 * WEIGHT_SCALE (edge cost + focus estimate), a power of 2
    while n_buckets <= 7 * (top + WEIGHT_SCALE):
        n_buckets *= 2
    state = FieldState(zeroed((ny, nx), np.float64), weights, zeroed(n, np.int64), np.empty(n, dtype=np.int32),
                       np.empty(n, dtype=np.int32), np.full(n_buckets, -1, dtype=np.int32),
                       np.array([0, 0, n_buckets - 1, UNFOCUSED, -1], dtype=np.int64),
                       float(lattice / (5.0 * WEIGHT_SCALE)))
    if 0 <= goal_ix < nx and 0 <= goal_iy < ny:
        start = goal_iy * nx + goal_ix
        state.reached[start] = 1
        state.nxt[start] = -1
        state.prv[start] = -1
        state.head[0] = start
        state.meta[PENDING] = 1
        state.meta[GOAL] = start
    return state


@njit(cache=True, nogil=True, inline="always")
def to_focus(meta, nx, idx) -> int:
    """The octile distance from flat cell ``idx`` to the focus at the least weight, in the
    search's integer units (5 a straight step, 7 a diagonal one, times WEIGHT_SCALE): never more
    than the cost of any way there and changing by at most a step's cost, so keys never fall
    and a settled cell's distance is exact; 0 without a focus."""
    focus = meta[FOCUS]
    if focus < 0:
        return 0
    fy = focus // nx
    iy = idx // nx
    dx = abs(idx - iy * nx - (focus - fy * nx))
    dy = abs(iy - fy)
    return WEIGHT_SCALE * (5 * max(dx, dy) + 2 * min(dx, dy))


@njit(cache=True, nogil=True)
def aim(head, meta, nx, target) -> None:
    """Set the focus to cell ``target`` (flat) when the search has none yet: the goal, the only
    cell queued, moves to the bucket of its key; a search already running keeps its keys."""
    if meta[FOCUS] != UNFOCUSED:
        return
    if meta[CURRENT] != 0 or meta[PENDING] != 1 or meta[GOAL] < 0:
        meta[FOCUS] = NO_FOCUS
        return
    meta[FOCUS] = target
    key = to_focus(meta, nx, meta[GOAL])
    head[0] = -1
    head[key & meta[MASK]] = meta[GOAL]
    meta[CURRENT] = key


@njit(cache=True, nogil=True)
def expand(values, weights, reached, nxt, prv, head, meta, unit, target) -> None:
    """Process whole buckets until cell ``target`` (flat index) is settled, or every reachable
    cell is when ``target`` < 0, or nothing is left open; a settled cell's value goes to ``values``.
    The first call chooses the focus (``target``, or none when it is < 0: see :func:`aim`)."""
    if meta[PENDING] == 0:
        return
    ny, nx = weights.shape
    aim(head, meta, nx, target)
    current, pending, mask = meta[CURRENT], meta[PENDING], meta[MASK]
    while pending > 0 and (target < 0 or reached[target] == 0
                           or reached[target] - 1 + to_focus(meta, nx, target) >= current):
        b = current & mask
        while head[b] >= 0:
            idx = head[b]
            following = nxt[idx]
            head[b] = following
            if following >= 0:
                prv[following] = -1
            pending -= 1
            iy = idx // nx
            ix = idx - iy * nx
            g = reached[idx] - 1  # its distance (its key less its estimate to the focus)
            values[iy, ix] = g * unit  # settled: what the whole-map pass computes (d * unit)
            w0 = np.int64(weights[iy, ix])
            for dy in range(-1, 2):
                y2 = iy + dy
                if y2 < 0 or y2 >= ny:
                    continue
                for dx in range(-1, 2):
                    if dx == 0 and dy == 0:
                        continue
                    x2 = ix + dx
                    if x2 < 0 or x2 >= nx:
                        continue
                    w = np.int64(weights[y2, x2])
                    if w == 0:
                        continue
                    if w0 > 0 and w0 < w:
                        w = w0
                    nd = g + (7 if dx != 0 and dy != 0 else 5) * w
                    j = y2 * nx + x2
                    old = reached[j]
                    if old != 0 and old <= nd + 1:
                        continue
                    if old != 0:  # open (a settled cell is never improved): unlink it from its bucket
                        p, q = prv[j], nxt[j]
                        if p >= 0:
                            nxt[p] = q
                        else:
                            head[(old - 1 + to_focus(meta, nx, j)) & mask] = q
                        if q >= 0:
                            prv[q] = p
                    else:
                        pending += 1
                    reached[j] = nd + 1
                    nb = (nd + to_focus(meta, nx, j)) & mask
                    first = head[nb]
                    nxt[j] = first
                    prv[j] = -1
                    if first >= 0:
                        prv[first] = j
                    head[nb] = j
        current += 1
    meta[CURRENT] = current
    meta[PENDING] = pending


@njit(cache=True, nogil=True)
def field_value(fs, ix, iy) -> float:
    """Distance (m) from field cell (ix, iy) to the goal, expanding the search until it is
    settled; inf outside the grid or where the goal cannot be reached (remembered in ``values``)."""
    ny, nx = fs.values.shape
    if ix < 0 or iy < 0 or ix >= nx or iy >= ny:
        return math.inf
    v = fs.values[iy, ix]
    if v != 0.0 or fs.reached.shape[0] == 0:  # known, or compacted (only the goal cell holds 0.0)
        return v
    idx = iy * nx + ix
    r = fs.reached[idx]
    if r == 0 and fs.weights[iy, ix] == 0:
        fs.values[iy, ix] = math.inf  # never entered (the goal cell, the only one expanded at weight 0, has r = 1)
        return math.inf
    if r == 0 or r - 1 + to_focus(fs.meta, nx, idx) >= fs.meta[CURRENT]:
        expand(fs.values, fs.weights, fs.reached, fs.nxt, fs.prv, fs.head, fs.meta, fs.unit, np.int64(idx))
        r = fs.reached[idx]
        if r == 0 or r - 1 + to_focus(fs.meta, nx, idx) >= fs.meta[CURRENT]:
            fs.values[iy, ix] = math.inf
            return math.inf
    return (r - 1) * fs.unit


@njit(cache=True, nogil=True)
def expand_all(fs) -> None:
    """Settle every reachable cell and mark every other cell inf in ``values``."""
    expand(fs.values, fs.weights, fs.reached, fs.nxt, fs.prv, fs.head, fs.meta, fs.unit, np.int64(-1))
    ny, nx = fs.values.shape
    if fs.reached.shape[0] == 0:
        return
    for iy in range(ny):
        for ix in range(nx):
            if fs.reached[iy * nx + ix] == 0:
                fs.values[iy, ix] = math.inf
