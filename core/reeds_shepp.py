"""Reeds-Shepp shortest paths (Reeds & Shepp 1990) as numba kernels, plus thin Python helpers.

The goal pose is expressed in the start frame and scaled to a unit turning radius. Eight base
formulas (paper section 8) are evaluated under the *timeflip* ``(x, y, phi) -> (-x, y, -phi)``
(every segment driven in the other gear), the *reflect* ``(x, y, phi) -> (x, -y, -phi)``
(L and R swapped) and, for the asymmetric families, the *backwards* transform (the goal-to-start
problem, whose solution is read in reverse order). That is 44 formula evaluations, which cover
the 48 words of the paper (the C|C|C words come out of both the forward and the backwards
C|C|C formula, which also give C|CC and CC|C). See docs/reeds_shepp.md.

Segment codes: ``SEG_S`` straight, ``SEG_L`` left (counter-clockwise), ``SEG_R`` right. Segment
lengths are signed metres (negative = reverse gear); arcs are measured along the path.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numba import njit

from .errors import InputError, require_finite, require_positive
from .geometry import wrap_angle_upper

SEG_S, SEG_L, SEG_R = 0, 1, 2
MAX_SEGMENTS = 5
MAX_CANDIDATES = 64

_PI = math.pi
_HALF_PI = 0.5 * math.pi
_TOL = 1e-10  # slack on the sign constraints and zero-length test (unit-radius units)
_TIE = 1e-9  # lengths closer than this (unit radius) are ties; fewer segments win

# Base words, segment types in order (padded with -1). Index = formula id.
_F_LSL, _F_LSR, _F_LRL, _F_LRLR_A, _F_LRLR_B, _F_LRSL, _F_LRSR, _F_LRSLR = 0, 1, 2, 3, 4, 5, 6, 7
_N_FORMULAS = 8
_WORD_TYPES = (
    (SEG_L, SEG_S, SEG_L, -1, -1),
    (SEG_L, SEG_S, SEG_R, -1, -1),
    (SEG_L, SEG_R, SEG_L, -1, -1),
    (SEG_L, SEG_R, SEG_L, SEG_R, -1),
    (SEG_L, SEG_R, SEG_L, SEG_R, -1),
    (SEG_L, SEG_R, SEG_S, SEG_L, -1),
    (SEG_L, SEG_R, SEG_S, SEG_R, -1),
    (SEG_L, SEG_R, SEG_S, SEG_L, SEG_R),
)
_WORD_NSEG = (3, 3, 3, 4, 4, 4, 4, 5)
# Whether the backwards transform yields new words (the word is not its own reversal up to reflect).
_WORD_BACKWARDS = (False, False, True, False, False, True, True, False)


# --------------------------------------------------------------------------------------------
# scalar helpers
# --------------------------------------------------------------------------------------------


@njit(cache=True, nogil=True)
def _to_unit_frame(x0, y0, th0, x1, y1, th1, radius):
    """Goal pose in the start frame, positions divided by the radius."""
    c = math.cos(th0)
    s = math.sin(th0)
    dx = x1 - x0
    dy = y1 - y0
    return (c * dx + s * dy) / radius, (-s * dx + c * dy) / radius, wrap_angle_upper(th1 - th0)


# --------------------------------------------------------------------------------------------
# base formulas, unit radius; each returns (ok, p0, p1, p2, p3, p4) with signed lengths
# --------------------------------------------------------------------------------------------


@njit(cache=True, nogil=True)
def _lsl(x, y, phi, sp, cp, bound):
    """L+ S+ L+: straight along the line joining the two left-circle centres."""
    a = x - sp
    b = y - 1.0 + cp
    u = math.sqrt(a * a + b * b)
    if u + abs(phi) >= bound:  # t + v = phi (mod 2 pi), phi is already in (-pi, pi]
        return False, 0.0, 0.0, 0.0, 0.0, 0.0
    t = math.atan2(b, a)
    if t < -_TOL:
        return False, 0.0, 0.0, 0.0, 0.0, 0.0
    v = wrap_angle_upper(phi - t)
    if v < -_TOL:
        return False, 0.0, 0.0, 0.0, 0.0, 0.0
    return True, t, u, v, 0.0, 0.0


@njit(cache=True, nogil=True)
def _lsr(x, y, phi, sp, cp, bound):
    """L+ S+ R+: inner tangent between the start left circle and the goal right circle."""
    a = x + sp
    b = y - 1.0 - cp
    d2 = a * a + b * b
    if d2 < 4.0:
        return False, 0.0, 0.0, 0.0, 0.0, 0.0
    u = math.sqrt(d2 - 4.0)
    if u + abs(phi) >= bound:  # t - v = phi (mod 2 pi)
        return False, 0.0, 0.0, 0.0, 0.0, 0.0
    t = math.atan2(b * u + 2.0 * a, a * u - 2.0 * b)  # atan2(b, a) + atan2(2, u)
    v = wrap_angle_upper(t - phi)
    if t < -_TOL or v < -_TOL:
        return False, 0.0, 0.0, 0.0, 0.0, 0.0
    return True, t, u, v, 0.0, 0.0


@njit(cache=True, nogil=True)
def _lrl(x, y, phi, sp, cp, bound):
    """L+ R- L: three tangent circles (C|C|C when the last arc is forward, C|CC when reverse)."""
    a = x - sp
    b = y - 1.0 + cp
    d2 = a * a + b * b
    if d2 > 16.0 or d2 >= 4.0 * bound * bound:  # |u| = 2 asin(d / 4) >= d / 2
        return False, 0.0, 0.0, 0.0, 0.0, 0.0
    u = -2.0 * math.asin(0.25 * math.sqrt(d2))
    if abs(wrap_angle_upper(phi + u)) - u >= bound:  # t + v = phi + u (mod 2 pi)
        return False, 0.0, 0.0, 0.0, 0.0, 0.0
    t = wrap_angle_upper(math.atan2(b, a) + 0.5 * u + _PI)
    v = wrap_angle_upper(phi - t + u)
    if t < -_TOL or u > _TOL:
        return False, 0.0, 0.0, 0.0, 0.0, 0.0
    return True, t, u, v, 0.0, 0.0


@njit(cache=True, nogil=True)
def _tau_omega(u, v, a, b, phi):
    """First and last arc of the CCCC words given the two middle arcs ``u`` and ``v``."""
    delta = wrap_angle_upper(u - v)
    A = math.sin(u) - math.sin(delta)
    B = math.cos(u) - math.cos(delta) - 1.0
    t1 = math.atan2(b * A - a * B, a * A + b * B)
    t2 = 2.0 * (math.cos(delta) - math.cos(v) - math.cos(u)) + 3.0
    tau = wrap_angle_upper(t1 + _PI) if t2 < 0.0 else wrap_angle_upper(t1)
    omega = wrap_angle_upper(tau - u + v - phi)
    return tau, omega


@njit(cache=True, nogil=True)
def _lrlr_a(x, y, phi, sp, cp, bound):
    """L+ R+ L- R- (CCu|CuC): middle arcs of equal length u."""
    a = x + sp
    b = y - 1.0 - cp
    d2 = a * a + b * b
    if d2 > 4.0:
        return False, 0.0, 0.0, 0.0, 0.0, 0.0
    rho = 0.25 * (2.0 + math.sqrt(d2))
    if rho > 1.0:
        return False, 0.0, 0.0, 0.0, 0.0, 0.0
    u = math.acos(rho)
    if 2.0 * u + abs(wrap_angle_upper(phi + 2.0 * u)) >= bound:  # t - v = phi + 2u (mod 2 pi)
        return False, 0.0, 0.0, 0.0, 0.0, 0.0
    t, v = _tau_omega(u, -u, a, b, phi)
    if t < -_TOL or v > _TOL:
        return False, 0.0, 0.0, 0.0, 0.0, 0.0
    return True, t, u, -u, v, 0.0


@njit(cache=True, nogil=True)
def _lrlr_b(x, y, phi, sp, cp, bound):
    """L+ R- L- R+ (C|CuCu|C): middle arcs of equal length u."""
    a = x + sp
    b = y - 1.0 - cp
    rho = (20.0 - a * a - b * b) / 16.0
    if rho < 0.0 or rho > 1.0:
        return False, 0.0, 0.0, 0.0, 0.0, 0.0
    u = -math.acos(rho)
    if u < -_HALF_PI or abs(phi) - 2.0 * u >= bound:  # t - v = phi (mod 2 pi)
        return False, 0.0, 0.0, 0.0, 0.0, 0.0
    t, v = _tau_omega(u, u, a, b, phi)
    if t < -_TOL or v < -_TOL:
        return False, 0.0, 0.0, 0.0, 0.0, 0.0
    return True, t, u, u, v, 0.0


@njit(cache=True, nogil=True)
def _lrsl(x, y, phi, sp, cp, bound):
    """L+ R-(pi/2) S- L- (C|C(pi/2)SC)."""
    a = x - sp
    b = y - 1.0 + cp
    rho2 = a * a + b * b
    if rho2 < 4.0:
        return False, 0.0, 0.0, 0.0, 0.0, 0.0
    r = math.sqrt(rho2 - 4.0)
    u = 2.0 - r
    if u > _TOL or _HALF_PI - u + abs(wrap_angle_upper(phi - _HALF_PI)) >= bound:  # t + v = phi - pi/2
        return False, 0.0, 0.0, 0.0, 0.0, 0.0
    t = math.atan2(a * r - 2.0 * b, -2.0 * a - b * r)  # atan2(b, a) + atan2(r, -2)
    v = wrap_angle_upper(phi - _HALF_PI - t)
    if t < -_TOL or u > _TOL or v > _TOL:
        return False, 0.0, 0.0, 0.0, 0.0, 0.0
    return True, t, -_HALF_PI, u, v, 0.0


@njit(cache=True, nogil=True)
def _lrsr(x, y, phi, sp, cp, bound):
    """L+ R-(pi/2) S- R- (C|C(pi/2)SC, same-side last arc)."""
    a = x + sp
    b = y - 1.0 - cp
    rho2 = a * a + b * b
    if rho2 < 4.0:
        return False, 0.0, 0.0, 0.0, 0.0, 0.0
    rho = math.sqrt(rho2)
    u = 2.0 - rho
    if _HALF_PI - u + abs(wrap_angle_upper(phi - _HALF_PI)) >= bound:  # t - v = phi - pi/2
        return False, 0.0, 0.0, 0.0, 0.0, 0.0
    t = math.atan2(a, -b)
    v = wrap_angle_upper(t + _HALF_PI - phi)
    if t < -_TOL or u > _TOL or v > _TOL:
        return False, 0.0, 0.0, 0.0, 0.0, 0.0
    return True, t, -_HALF_PI, u, v, 0.0


@njit(cache=True, nogil=True)
def _lrslr(x, y, phi, sp, cp, bound):
    """L+ R-(pi/2) S- L-(pi/2) R+ (C|C(pi/2)SC(pi/2)|C)."""
    a = x + sp
    b = y - 1.0 - cp
    rho2 = a * a + b * b
    if rho2 < 4.0:
        return False, 0.0, 0.0, 0.0, 0.0, 0.0
    u = 4.0 - math.sqrt(rho2 - 4.0)
    if u > _TOL or _PI - u + abs(phi) >= bound:  # t - v = phi
        return False, 0.0, 0.0, 0.0, 0.0, 0.0
    t = wrap_angle_upper(math.atan2((4.0 - u) * a - 2.0 * b, -2.0 * a + (u - 4.0) * b))
    v = wrap_angle_upper(t - phi)
    if t < -_TOL or v < -_TOL:
        return False, 0.0, 0.0, 0.0, 0.0, 0.0
    return True, t, -_HALF_PI, u, -_HALF_PI, v


@njit(cache=True, nogil=True)
def _formula(fid, x, y, phi, sp, cp, bound):
    if fid == _F_LSL:
        return _lsl(x, y, phi, sp, cp, bound)
    if fid == _F_LSR:
        return _lsr(x, y, phi, sp, cp, bound)
    if fid == _F_LRL:
        return _lrl(x, y, phi, sp, cp, bound)
    if fid == _F_LRLR_A:
        return _lrlr_a(x, y, phi, sp, cp, bound)
    if fid == _F_LRLR_B:
        return _lrlr_b(x, y, phi, sp, cp, bound)
    if fid == _F_LRSL:
        return _lrsl(x, y, phi, sp, cp, bound)
    if fid == _F_LRSR:
        return _lrsr(x, y, phi, sp, cp, bound)
    return _lrslr(x, y, phi, sp, cp, bound)


@njit(cache=True, nogil=True)
def _transformed(x, y, phi, sp, cp, xb, yb, variant):
    """Input of a formula under variant bits: 1 timeflip, 2 reflect, 4 backwards."""
    if variant & 4:
        x, y = xb, yb
    if variant & 1:
        x = -x
        phi = -phi
        sp = -sp
    if variant & 2:
        y = -y
        phi = -phi
        sp = -sp
    return x, y, phi, sp, cp


# --------------------------------------------------------------------------------------------
# public kernels
# --------------------------------------------------------------------------------------------


@njit(cache=True, nogil=True)
def _keep(best, res):
    """``best`` or the length of formula result ``res`` if that is valid and shorter."""
    ok, p0, p1, p2, p3, p4 = res
    if ok:
        total = abs(p0) + abs(p1) + abs(p2) + abs(p3) + abs(p4)
        if total < best:
            return total
    return best


@njit(cache=True, nogil=True)
def _unit_min_length(x, y, phi):
    """Shortest Reeds-Shepp length for unit radius; no allocation. Each formula gets the best
    length so far and skips its trigonometry when a cheap lower bound already reaches it."""
    sp = math.sin(phi)
    cp = math.cos(phi)
    xb = x * cp + y * sp
    yb = x * sp - y * cp
    best = math.inf
    for v in range(4):
        tx, ty, tphi, tsp, tcp = _transformed(x, y, phi, sp, cp, xb, yb, v)
        best = _keep(best, _lsl(tx, ty, tphi, tsp, tcp, best))
        best = _keep(best, _lsr(tx, ty, tphi, tsp, tcp, best))
    for v in range(8):
        tx, ty, tphi, tsp, tcp = _transformed(x, y, phi, sp, cp, xb, yb, v)
        best = _keep(best, _lrl(tx, ty, tphi, tsp, tcp, best))
        best = _keep(best, _lrsl(tx, ty, tphi, tsp, tcp, best))
        best = _keep(best, _lrsr(tx, ty, tphi, tsp, tcp, best))
    for v in range(4):
        tx, ty, tphi, tsp, tcp = _transformed(x, y, phi, sp, cp, xb, yb, v)
        best = _keep(best, _lrlr_a(tx, ty, tphi, tsp, tcp, best))
        best = _keep(best, _lrlr_b(tx, ty, tphi, tsp, tcp, best))
        best = _keep(best, _lrslr(tx, ty, tphi, tsp, tcp, best))
    return best


@njit(cache=True, nogil=True)
def rs_distance(x0, y0, th0, x1, y1, th1, radius) -> float:
    """Length (metres) of the shortest Reeds-Shepp path between two poses; allocation-free."""
    x, y, phi = _to_unit_frame(x0, y0, th0, x1, y1, th1, radius)
    return _unit_min_length(x, y, phi) * radius


@njit(cache=True, nogil=True)
def _write_word(types_out, lengths_out, nseg_out, row, fid, variant, p0, p1, p2, p3, p4, radius):
    """Write one transformed word into row ``row``, dropping zero segments and merging equal
    neighbours. Returns the number of segments kept."""
    n = _WORD_NSEG[fid]
    word = _WORD_TYPES[fid]
    params = (p0, p1, p2, p3, p4)
    flip = -1.0 if variant & 1 else 1.0
    kept = 0
    for k in range(n):
        i = n - 1 - k if variant & 4 else k
        seg = word[i]
        if (variant & 2) and seg != SEG_S:
            seg = SEG_R if seg == SEG_L else SEG_L
        length = params[i] * flip
        if abs(length) <= _TOL:
            continue
        if kept > 0 and types_out[row, kept - 1] == seg and (lengths_out[row, kept - 1] > 0) == (length > 0):
            lengths_out[row, kept - 1] += length * radius
            continue
        types_out[row, kept] = seg
        lengths_out[row, kept] = length * radius
        kept += 1
    for k in range(kept, MAX_SEGMENTS):
        types_out[row, k] = SEG_S
        lengths_out[row, k] = 0.0
    nseg_out[row] = kept
    return kept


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
    x, y, phi = _to_unit_frame(x0, y0, th0, x1, y1, th1, radius)
    sp = math.sin(phi)
    cp = math.cos(phi)
    xb = x * cp + y * sp
    yb = x * sp - y * cp
    count = 0
    dup_tol = _TIE * radius
    for fid in range(_N_FORMULAS):
        nvar = 8 if _WORD_BACKWARDS[fid] else 4
        for variant in range(nvar):
            tx, ty, tphi, tsp, tcp = _transformed(x, y, phi, sp, cp, xb, yb, variant)
            ok, p0, p1, p2, p3, p4 = _formula(fid, tx, ty, tphi, tsp, tcp, math.inf)
            if not ok:
                continue
            _write_word(types_out, lengths_out, nseg_out, np.int64(count), fid, variant, p0, p1, p2, p3, p4, radius)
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
# sampling
# --------------------------------------------------------------------------------------------


@njit(cache=True, nogil=True)
def _pieces(length, step):
    """Number of pieces a segment of |length| metres is cut into (0 for a zero-length one)."""
    a = abs(length)
    if a == 0.0:
        return 0
    k = int(math.ceil(a / step - 1e-9))
    return k if k > 1 else 1


@njit(cache=True, nogil=True)
def _advance(x, y, th, seg, s, radius):
    """Pose after driving signed arc length ``s`` on segment type ``seg`` (exact)."""
    if seg == SEG_S:
        return x + s * math.cos(th), y + s * math.sin(th), th
    kappa = 1.0 / radius if seg == SEG_L else -1.0 / radius
    dth = kappa * s
    chord = 2.0 * math.sin(0.5 * dth) / kappa
    mid = th + 0.5 * dth
    return x + chord * math.cos(mid), y + chord * math.sin(mid), th + dth


@njit(cache=True, nogil=True)
def rs_sample_count(lengths, nseg, step) -> int:
    """Number of rows ``rs_sample`` writes for these segments and step (an exact upper bound)."""
    if not step > 0.0:
        raise ValueError("step must be > 0")
    rows = 1
    for k in range(nseg):
        rows += _pieces(lengths[k], step)
    return rows


@njit(cache=True, nogil=True)
def rs_sample(x0, y0, th0, types, lengths, nseg, radius, step, out) -> int:
    """Sample a path from (x0, y0, th0) into rows (x, y, theta, direction) of ``out`` float64[M, 4]:
    the start, points at most ``step`` metres apart along the path, every segment boundary and
    the exact end. ``direction`` is the gear used to leave the row (the last row repeats the
    previous one); theta is the heading in (-pi, pi]. Returns the number of rows written."""
    if out.shape[0] < rs_sample_count(lengths, nseg, step) or out.shape[1] < 4:
        raise ValueError("out is smaller than rs_sample_count(lengths, nseg, step) x 4")
    x = x0
    y = y0
    th = th0
    out[0, 0] = x
    out[0, 1] = y
    out[0, 2] = wrap_angle_upper(th)
    out[0, 3] = 1.0
    row = 1
    for k in range(nseg):
        length = lengths[k]
        npieces = _pieces(length, step)
        if npieces == 0:
            continue
        gear = 1.0 if length > 0.0 else -1.0
        out[row - 1, 3] = gear
        seg = types[k]
        for j in range(1, npieces + 1):
            s = length * j / npieces
            px, py, pth = _advance(x, y, th, seg, s, radius)
            out[row, 0] = px
            out[row, 1] = py
            out[row, 2] = wrap_angle_upper(pth)
            out[row, 3] = gear
            row += 1
        x, y, th = _advance(x, y, th, seg, length, radius)
    return row


# --------------------------------------------------------------------------------------------
# Python helpers
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ReedsSheppPath:
    """A Reeds-Shepp path: segment types (SEG_*), signed lengths in metres, total length."""

    types: tuple[int, ...]
    lengths: tuple[float, ...]
    length: float

    @property
    def word(self) -> str:
        """The word, e.g. ``"L+S-R+"`` (``-`` = reverse gear)."""
        letters = {SEG_S: "S", SEG_L: "L", SEG_R: "R"}
        pairs = zip(self.types, self.lengths, strict=True)
        return "".join(f"{letters[t]}{'+' if s >= 0 else '-'}" for t, s in pairs)

    @property
    def cusps(self) -> int:
        """Number of gear changes along the path."""
        return sum(1 for a, b in zip(self.lengths, self.lengths[1:], strict=False) if (a > 0) != (b > 0))


def _pose(field: str, pose: Sequence[float]) -> tuple[float, float, float]:
    try:
        values = tuple(pose)
    except TypeError:
        raise InputError(field, pose, "must be a pose (x, y, theta)") from None
    if len(values) != 3:
        raise InputError(field, pose, "must be a pose (x, y, theta)")
    names = ("x", "y", "theta")
    return tuple(require_finite(f"{field}.{n}", v) for n, v in zip(names, values, strict=True))  # type: ignore[return-value]


def _path_from_row(types: np.ndarray, lengths: np.ndarray, n: int) -> ReedsSheppPath:
    segs = tuple(int(t) for t in types[:n])
    lens = tuple(float(v) for v in lengths[:n])
    return ReedsSheppPath(segs, lens, float(sum(abs(v) for v in lens)))


def shortest_path(
    start: Sequence[float], goal: Sequence[float], radius: float
) -> ReedsSheppPath | None:
    """Shortest Reeds-Shepp path from ``start`` to ``goal`` (poses ``(x, y, theta)``)."""
    s = _pose("start", start)
    g = _pose("goal", goal)
    r = require_positive("radius", radius)
    types = np.zeros(MAX_SEGMENTS, dtype=np.int64)
    lengths = np.zeros(MAX_SEGMENTS, dtype=np.float64)
    n, total = rs_shortest(s[0], s[1], s[2], g[0], g[1], g[2], r, types, lengths)
    if not math.isfinite(total):
        return None
    return _path_from_row(types, lengths, int(n))


def all_paths(start: Sequence[float], goal: Sequence[float], radius: float) -> list[ReedsSheppPath]:
    """Every distinct Reeds-Shepp candidate from ``start`` to ``goal``, shortest first."""
    s = _pose("start", start)
    g = _pose("goal", goal)
    r = require_positive("radius", radius)
    types = np.zeros((MAX_CANDIDATES, MAX_SEGMENTS), dtype=np.int64)
    lengths = np.zeros((MAX_CANDIDATES, MAX_SEGMENTS), dtype=np.float64)
    nseg = np.zeros(MAX_CANDIDATES, dtype=np.int64)
    count = rs_candidates(s[0], s[1], s[2], g[0], g[1], g[2], r, types, lengths, nseg)
    paths = [_path_from_row(types[i], lengths[i], int(nseg[i])) for i in range(count)]
    paths.sort(key=lambda p: (p.length, len(p.types)))
    return paths


def sample_path(start: Sequence[float], path: ReedsSheppPath, radius: float, step: float) -> np.ndarray:
    """Poses (N, 4) ``(x, y, theta, direction)`` along ``path`` from ``start``, at most ``step``
    metres apart, including every segment boundary and the exact end."""
    s = _pose("start", start)
    r = require_positive("radius", radius)
    h = require_positive("step", step)
    n = len(path.types)
    if n > MAX_SEGMENTS or len(path.lengths) != n:
        raise InputError("path", path, f"needs equal numbers (<= {MAX_SEGMENTS}) of types and lengths")
    if any(t not in (SEG_S, SEG_L, SEG_R) for t in path.types):
        raise InputError("path.types", path.types, "segment types must be SEG_S, SEG_L or SEG_R")
    types = np.array(path.types, dtype=np.int64)
    lengths = np.array([require_finite("path.lengths", v) for v in path.lengths], dtype=np.float64)
    out = np.empty((rs_sample_count(lengths, n, h), 4), dtype=np.float64)
    rows = rs_sample(s[0], s[1], s[2], types, lengths, n, r, h, out)
    return out[:rows]
