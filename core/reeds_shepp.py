"""Reeds-Shepp shortest paths (Reeds & Shepp 1990) as numba kernels, plus thin Python helpers.

The goal pose is expressed in the start frame and scaled to a unit turning radius. Eight base
formulas (paper section 8) are evaluated under the *timeflip* ``(x, y, phi) -> (-x, y, -phi)``
(every segment driven in the other gear), the *reflect* ``(x, y, phi) -> (x, -y, -phi)``
(L and R swapped) and, for the asymmetric families, the *backwards* transform (the goal-to-start
problem, whose solution is read in reverse order). That is 44 formula evaluations, which cover
the 48 words of the paper (the C|C|C words come out of both the forward and the backwards
C|C|C formula, which also give C|CC and CC|C). See docs/reeds_shepp.md.

The formulas and transforms are in :mod:`.reeds_shepp_words`; the path type, segment codes and
sampling in :mod:`.reeds_shepp_path` (re-exported here). ``rs_candidates`` stays in this file: the
numba cache names it after it (``reeds_shepp.rs_candidates``, which ``service/precompile.py`` waits for).

Segment codes: ``SEG_S`` straight, ``SEG_L`` left (counter-clockwise), ``SEG_R`` right. Segment
lengths are signed metres (negative = reverse gear); arcs are measured along the path.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numba import njit

from .errors import require_positive
from .geometry import pose_floats
from .reeds_shepp_path import MAX_SEGMENTS, SEG_S, ReedsSheppPath
from .reeds_shepp_path import SEG_L as SEG_L  # re-exported with the sampling: importers name this module
from .reeds_shepp_path import SEG_R as SEG_R
from .reeds_shepp_path import rs_sample as rs_sample
from .reeds_shepp_path import rs_sample_count as rs_sample_count
from .reeds_shepp_path import sample_path as sample_path
from .reeds_shepp_words import (
    N_FORMULAS,
    WORD_BACKWARDS,
    formula,
    to_unit_frame,
    transformed,
    unit_min_length,
    write_word,
)

MAX_CANDIDATES = 64

_TIE = 1e-9  # lengths closer than this (unit radius) are ties; fewer segments win


@njit(cache=True, nogil=True)
def rs_distance(x0, y0, th0, x1, y1, th1, radius) -> float:
    """Length (metres) of the shortest Reeds-Shepp path between two poses; allocation-free."""
    x, y, phi = to_unit_frame(x0, y0, th0, x1, y1, th1, radius)
    return unit_min_length(x, y, phi) * radius


@njit(cache=True, nogil=True)
def _same_path(types_out, lengths_out, nseg_out, i, j, tol):
    if nseg_out[i] != nseg_out[j]:
        return False
    for k in range(nseg_out[i]):
        if types_out[i, k] != types_out[j, k] or abs(lengths_out[i, k] - lengths_out[j, k]) > tol:
            return False
    return True


@njit(cache=True, nogil=True)
def rs_candidates(x0, y0, th0, x1, y1, th1, radius, types_out, lengths_out, nseg_out) -> int:
    """All valid, distinct Reeds-Shepp candidate paths from pose 0 to pose 1 (turning radius
    ``radius``). Writes rows of ``types_out`` int64[MAX_CANDIDATES, MAX_SEGMENTS],
    ``lengths_out`` float64[MAX_CANDIDATES, MAX_SEGMENTS] (signed metres) and ``nseg_out``
    int64[MAX_CANDIDATES]; returns the number of rows written (unsorted)."""
    x, y, phi = to_unit_frame(x0, y0, th0, x1, y1, th1, radius)
    sp = math.sin(phi)
    cp = math.cos(phi)
    xb = x * cp + y * sp
    yb = x * sp - y * cp
    count = np.int64(0)  # not a literal: _same_path compiles once (int64), not also for Literal[int](0)
    dup_tol = _TIE * radius
    for fid in range(N_FORMULAS):
        nvar = 8 if WORD_BACKWARDS[fid] else 4
        for variant in range(nvar):
            tphi, al, bl, dl, ar, br, dr = transformed(x, y, phi, sp, cp, xb, yb, variant)
            ok, p0, p1, p2, p3, p4 = formula(fid, tphi, al, bl, dl, ar, br, dr, math.inf)
            if not ok:
                continue
            write_word(types_out, lengths_out, nseg_out, np.int64(count), fid, variant, p0, p1, p2, p3, p4, radius)
            duplicate = False
            for j in range(count):
                if _same_path(types_out, lengths_out, nseg_out, j, count, dup_tol):
                    duplicate = True
                    break
            if not duplicate:
                count += 1
    return count


@njit(cache=True, nogil=True)
def _cusps(lengths, nseg, i):
    c = 0
    for k in range(1, nseg[i]):
        if (lengths[i, k] > 0.0) != (lengths[i, k - 1] > 0.0):
            c += 1
    return c


@njit(cache=True, nogil=True)
def _pick_shortest(lengths, nseg, count, radius):
    """Index and length of the shortest row; ties (within 1e-9 * radius) go to fewer segments,
    then fewer cusps, then the earlier row."""
    best = -1
    best_len = math.inf
    best_nseg = 0
    best_cusps = 0
    tie = _TIE * radius
    for i in range(count):
        total = 0.0
        for k in range(nseg[i]):
            total += abs(lengths[i, k])
        cusps = _cusps(lengths, nseg, i)
        better = total < best_len - tie
        if not better and total <= best_len + tie:
            better = nseg[i] < best_nseg or (nseg[i] == best_nseg and cusps < best_cusps)
        if better:
            best = i
            best_len = total
            best_nseg = nseg[i]
            best_cusps = cusps
    return best, best_len


@njit(cache=True, nogil=True)
def rs_shortest(x0, y0, th0, x1, y1, th1, radius, types_out, lengths_out):
    """Shortest Reeds-Shepp path: fills ``types_out`` int64[5] and ``lengths_out`` float64[5]
    (signed metres, unused slots zero); returns ``(nseg, total_length_m)``. Among paths of
    equal length (within 1e-9 * radius) the one with fewer segments is chosen."""
    types = np.empty((MAX_CANDIDATES, MAX_SEGMENTS), dtype=np.int64)
    lengths = np.empty((MAX_CANDIDATES, MAX_SEGMENTS), dtype=np.float64)
    nseg = np.empty(MAX_CANDIDATES, dtype=np.int64)
    count = rs_candidates(x0, y0, th0, x1, y1, th1, radius, types, lengths, nseg)
    best, best_len = _pick_shortest(lengths, nseg, count, radius)
    for k in range(MAX_SEGMENTS):
        types_out[k] = SEG_S
        lengths_out[k] = 0.0
    if best < 0:  # cannot happen for finite input: some CSC or CCC word always exists
        return 0, math.inf
    for k in range(nseg[best]):
        types_out[k] = types[best, k]
        lengths_out[k] = lengths[best, k]
    return nseg[best], best_len


# --------------------------------------------------------------------------------------------
# Python helpers
# --------------------------------------------------------------------------------------------


def _path_from_row(types: np.ndarray, lengths: np.ndarray, n: int) -> ReedsSheppPath:
    segs = tuple(int(t) for t in types[:n])
    lens = tuple(float(v) for v in lengths[:n])
    return ReedsSheppPath(segs, lens, float(sum(abs(v) for v in lens)))


def shortest_path(
    start: Sequence[float], goal: Sequence[float], radius: float
) -> ReedsSheppPath | None:
    """Shortest Reeds-Shepp path from ``start`` to ``goal`` (poses ``(x, y, theta)``)."""
    s = pose_floats("start", start)
    g = pose_floats("goal", goal)
    r = require_positive("radius", radius)
    types = np.zeros(MAX_SEGMENTS, dtype=np.int64)
    lengths = np.zeros(MAX_SEGMENTS, dtype=np.float64)
    n, total = rs_shortest(s[0], s[1], s[2], g[0], g[1], g[2], r, types, lengths)
    if not math.isfinite(total):
        return None
    return _path_from_row(types, lengths, int(n))


def all_paths(start: Sequence[float], goal: Sequence[float], radius: float) -> list[ReedsSheppPath]:
    """Every distinct Reeds-Shepp candidate from ``start`` to ``goal``, shortest first."""
    s = pose_floats("start", start)
    g = pose_floats("goal", goal)
    r = require_positive("radius", radius)
    types = np.zeros((MAX_CANDIDATES, MAX_SEGMENTS), dtype=np.int64)
    lengths = np.zeros((MAX_CANDIDATES, MAX_SEGMENTS), dtype=np.float64)
    nseg = np.zeros(MAX_CANDIDATES, dtype=np.int64)
    count = rs_candidates(s[0], s[1], s[2], g[0], g[1], g[2], r, types, lengths, nseg)
    paths = [_path_from_row(types[i], lengths[i], int(nseg[i])) for i in range(count)]
    paths.sort(key=lambda p: (p.length, len(p.types)))
    return paths
