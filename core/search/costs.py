"""Node costs: the price of one motion primitive (Nav2 Smac's penalties plus a cusp penalty and
a proximity cost near obstacles) and of an analytic Reeds-Shepp completion."""

from __future__ import annotations

import math

from numba import njit

from ..reeds_shepp import SEG_S


@njit(cache=True, nogil=True)
def proximity(x, y, th, circles, dist, res, inflation) -> float:
    """0 (far from obstacles) .. 1 (touching): how much of ``inflation`` metres of clearance the
    footprint lacks at this pose, estimated at each covering circle's centre.

    The gap subtracts the inscribed radius (circles[0, 2]), not the covering circle's own: for a
    rectangle the covering centres lie on the long axis and the inscribed radius is the half
    width, so ``dist - r_in`` is the side clearance at that centre (a slight over-estimate of the
    true clearance of that slice, never negative near a free side as ``dist - r_cover`` would be).
    It is a soft cost, not a collision test."""
    if inflation <= 0.0:
        return 0.0
    rows, cols = dist.shape
    c = math.cos(th)
    s = math.sin(th)
    worst = 0.0
    for i in range(1, circles.shape[0]):
        ox = x + c * circles[i, 0] - s * circles[i, 1]
        oy = y + s * circles[i, 0] + c * circles[i, 1]
        r = int(oy / res)
        k = int(ox / res)
        if r < 0 or k < 0 or r >= rows or k >= cols:
            return 1.0
        gap = dist[r, k] - circles[0, 2]
        lack = 1.0 - gap / inflation
        if lack > worst:
            worst = lack
    return min(worst, 1.0)


@njit(cache=True, nogil=True)
def primitive_cost(length, turn, gear, arrive_turn, arrive_dir, closeness, kp) -> float:
    """Cost of a primitive of ``length`` m with ``turn`` and ``gear`` entered after a primitive of
    ``arrive_turn`` / ``arrive_dir`` (0 at the start): turns cost non_straight_penalty (plus
    change_penalty when the turn direction changes), reverse costs reverse_penalty, being close
    to obstacles (``closeness`` 0..1) up to 1 + cost_penalty times more, a gear change cusp_penalty.
    In a reversed search (``kp.time_sign`` -1) a motion is driven in the other gear."""
    cost = length
    if turn != 0:
        if arrive_turn == turn:
            cost *= kp.non_straight_penalty
        else:
            cost *= kp.non_straight_penalty + kp.change_penalty
    if gear * kp.time_sign < 0.0:  # the gear it is driven in (a reversed search flips it)
        cost *= kp.reverse_penalty
    if kp.cost_penalty > 0.0:
        cost *= 1.0 + kp.cost_penalty * closeness
    if arrive_dir != 0 and gear != arrive_dir:
        cost += kp.cusp_penalty
    return cost


@njit(cache=True, nogil=True)
def reeds_shepp_cost(types, lengths, nseg, arrive_dir, kp) -> float:
    """Penalised cost of a Reeds-Shepp path entered with gear ``arrive_dir`` (0 = none): length,
    reverse and cusp penalties, and non_straight_penalty on its arcs."""
    cost = 0.0
    prev = arrive_dir
    for k in range(nseg):
        seg = abs(lengths[k])
        if seg == 0.0:
            continue
        g = 1 if lengths[k] > 0.0 else -1
        w = seg
        cost += w
        if g * kp.time_sign < 0.0:
            cost += w * (kp.reverse_penalty - 1.0)
        if prev != 0 and g != prev:
            cost += kp.cusp_penalty
        prev = g
    extra = 0.0
    for k in range(nseg):
        if types[k] != SEG_S:
            w = abs(lengths[k])
            if lengths[k] * kp.time_sign < 0.0:
                w *= kp.reverse_penalty
            extra += w * (kp.non_straight_penalty - 1.0)
    return cost + extra
