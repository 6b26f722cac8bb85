"""Analytic expansion: try to finish the search with an obstacle-free Reeds-Shepp path from the
expanded node to the goal, checked like a primitive; attempted more often near the goal."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..collision import advance, motion_free
from ..reeds_shepp import MAX_CANDIDATES, MAX_SEGMENTS, SEG_L, SEG_S, rs_candidates
from .costs import reeds_shepp_cost


@njit(cache=True, nogil=True)
def analytic_completion(x, y, th, arrive_dir, gx, gy, gt, kp, fp, grid, scratch, out_types, out_lengths):
    """The cheapest collision-free Reeds-Shepp completion among the ``analytic_candidates``
    cheapest words, each segment checked with :func:`motion_free` for footprint ``fp``. Writes
    the word into ``out_types`` / ``out_lengths``; returns (nseg, cost), nseg 0 if none."""
    return _completion(x, y, th, arrive_dir, gx, gy, gt, kp, fp, grid, scratch, out_types, out_lengths, np.bool_(False))


@njit(cache=True, nogil=True)
def tight_goal_completion(x, y, th, arrive_dir, gx, gy, gt, kp, fp, grid, scratch, out_types, out_lengths):
    """:func:`analytic_completion` towards a goal pressed against an obstacle (the padded
    footprint collides there): each word's last segment, the one that docks, is tested first.
    The same words pass (a word passes when every segment does, in any order), but a failing
    shot, which near such a goal fails where it docks, stops there instead of after sweeping
    the words' other segments (issue 23, docs/planners.md *Stalled searches*). Both shots pass
    ``end_first`` as a run-time boolean, so they share one compiled ``_completion`` (a literal
    ``True`` / ``False`` compiled two, one in each process of the cold-start split)."""
    return _completion(x, y, th, arrive_dir, gx, gy, gt, kp, fp, grid, scratch, out_types, out_lengths, np.bool_(True))


@njit(cache=True, nogil=True)
def _completion(x, y, th, arrive_dir, gx, gy, gt, kp, fp, grid, scratch, out_types, out_lengths, end_first):
    """The shot of :func:`analytic_completion` (``end_first``: of :func:`tight_goal_completion`)."""
    types = np.empty((MAX_CANDIDATES, MAX_SEGMENTS), dtype=np.int64)
    lengths = np.empty((MAX_CANDIDATES, MAX_SEGMENTS), dtype=np.float64)
    nsegs = np.empty(MAX_CANDIDATES, dtype=np.int64)
    count = rs_candidates(x, y, th, gx, gy, gt, kp.radius, types, lengths, nsegs)
    costs = np.empty(count)
    for i in range(count):
        total = 0.0
        reverse = False
        for k in range(nsegs[i]):
            total += abs(lengths[i, k])
            if lengths[i, k] < 0.0:
                reverse = True
        if total > kp.analytic_max_length or (reverse and not kp.allow_reverse):
            costs[i] = math.inf
        else:
            costs[i] = reeds_shepp_cost(types[i], lengths[i], nsegs[i], arrive_dir, kp)
    tries = min(count, kp.analytic_candidates)
    for _t in range(tries):
        i = _cheapest(costs, count)
        if i < 0:
            break
        costs_i = costs[i]
        costs[i] = math.inf  # taken: the next round picks the next cheapest
        if _word_free(x, y, th, types[i], lengths[i], nsegs[i], kp.radius, fp, grid, scratch, end_first):
            for k in range(MAX_SEGMENTS):
                out_types[k] = types[i, k]
                out_lengths[k] = lengths[i, k]
            return nsegs[i], costs_i
    return 0, math.inf


@njit(cache=True, nogil=True)
def _cheapest(costs, count) -> int:
    """Index of the smallest finite cost among the first ``count`` (the lowest index on a tie),
    -1 when none is finite. The few tries of :func:`analytic_completion` pick their words with it
    instead of sorting all candidates (``np.argsort`` compiles numba's quicksort, about a second
    of a cold start)."""
    best = -1
    best_cost = math.inf
    for i in range(count):
        if costs[i] < best_cost:
            best_cost = costs[i]
            best = i
    return best


@njit(cache=True, nogil=True)
def _word_free(x, y, th, types, lengths, nseg, radius, fp, grid, scratch, end_first) -> bool:
    """True when every segment of a Reeds-Shepp word from (x, y, th) passes :func:`motion_free`
    (``end_first``: the last segment tested first, then the others in order; the same answer)."""
    last = nseg - 1
    if end_first and last > 0:
        lx, ly, lth = x, y, th  # the last segment's start: the same advances as the loop below
        for k in range(last):
            lx, ly, lth = advance(lx, ly, lth, _turn(types[k]), lengths[k], radius)
        if not motion_free(lx, ly, lth, _turn(types[last]), lengths[last], radius, fp, grid, scratch):
            return False
    for k in range(nseg):
        if end_first and k == last and last > 0:
            break  # tested first
        turn = _turn(types[k])
        if not motion_free(x, y, th, turn, lengths[k], radius, fp, grid, scratch):
            return False
        x, y, th = advance(x, y, th, turn, lengths[k], radius)
    return True


@njit(cache=True, nogil=True)
def _turn(seg_type) -> int:
    """The turn (-1 right, 0 straight, +1 left) of a Reeds-Shepp segment type."""
    return 0 if seg_type == SEG_S else (1 if seg_type == SEG_L else -1)


@njit(cache=True, nogil=True)
def analytic_countdown(h, kp) -> int:
    """Expansions until the next analytic attempt: fewer as the heuristic ``h`` shrinks (Nav2's
    ``analytic_expansion_ratio`` rule), at least ceil(ratio)."""
    return max(int(math.ceil(kp.analytic_ratio)), int(h / kp.lattice / kp.analytic_ratio))
