"""A path's measures (length, cusps, max curvature, heading change: ``core.path.path_metrics``
without the clearance) combined from its parts, so that a fixed part's measures are computed
once per plant (``reply_parts`` keeps them with its wire part) and a request only measures its
searched legs and the joints between parts.

The parts partition the poses (``start`` .. ``end``, one after another). A part's own measures
cover the steps between its rows and the gear changes at its rows ``start + 1 .. end - 2`` (its
last row's gear is the one of the part that leaves it: not the part's own); the joints add the
step from each part's last row to the next part's first and the gear changes at every part's
first and last row. Cusps and max curvature are exactly ``path_metrics``'; length and heading
change are sums in another order (equal to within a few ulps of the total).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from corridor.core.path import PathPart, curvatures, path_steps


class Measures(NamedTuple):
    """Length (m), gear changes, max curvature (1/m; -inf without a step), |heading change| (rad)."""

    length: float
    cusps: int
    max_curvature: float
    heading_change: float


NO_STEPS = Measures(0.0, 0, -math.inf, 0.0)
#: ``core.path.curvatures``' threshold: a shorter step is a turn on the spot.
CURVATURE_EPS = 1e-9
TWO_PI = 2.0 * math.pi


def piece_measures(poses: np.ndarray, start: int, end: int) -> Measures:
    """The own measures of the part ``poses[start:end]`` of a path (see the module docstring)."""
    rows = poses[start:end]
    if len(rows) < 2:
        return NO_STEPS
    ds, dth = path_steps(rows)
    gears = rows[:-1, 3]
    changes = int(np.count_nonzero(gears[1:] != gears[:-1]))
    kappa = curvatures(rows, steps=(ds, dth))
    return Measures(float(ds.sum()), changes, float(kappa.max()), float(dth.sum()))


def edge_index(parts: list[PathPart], n: int) -> list[int]:
    """The rows of ``n`` poses that ``combined_from_edges`` reads, four per part (clipped to the
    poses): the row before the part's first, its first, the row before its last, its last; all
    the firsts' predecessors first, then the firsts, then the rows before the last, then the lasts."""
    top = n - 1
    before, first, penult, last = [], [], [], []
    for p in parts:
        start, end = p.start, p.end
        if start >= 1 and end <= n and end - start >= 2:  # the usual part: nothing to clip
            before.append(start - 1)
            first.append(start)
            penult.append(end - 2)
            last.append(end - 1)
            continue
        before.append(min(max(start - 1, 0), top))
        first.append(min(max(start, 0), top))
        penult.append(min(max(end - 2, 0), top))
        last.append(min(max(end - 1, 0), top))
    return before + first + penult + last


def combined_measures(poses: np.ndarray, parts: list[PathPart], own: list[Measures]) -> Measures:
    """The measures of the whole path from its parts' own measures (``own[i]`` of ``parts[i]``,
    which partition ``poses``) and the joints between them: ``path_metrics``' values. The joints
    are a few rows: read as Python floats, with numpy's formulas (``np.hypot``, the same wrap)."""
    n = len(poses)
    if n < 2:
        return Measures(0.0, 0, 0.0, 0.0)
    return combined_from_edges(n, parts, own, poses[edge_index(parts, n)].tolist())


def combined_from_edges(n: int, parts: list[PathPart], own: list[Measures], edges: list[list[float]]) -> Measures:
    """``combined_measures`` of a path of ``n`` (>= 2) poses from the rows ``edge_index`` names
    (``edges``, as lists of floats), which are all it reads of the poses."""
    count = len(parts)
    kept = [k for k, p in enumerate(parts) if p.end > p.start]  # an empty part has no rows and adds no joint
    dxs, dys, turns = [], [], []
    for k in kept[1:]:
        (x0, y0, th0, *_), (x1, y1, th1, *_) = edges[k], edges[count + k]
        dxs.append(x1 - x0)
        dys.append(y1 - y0)
        turns.append(abs((th1 - th0 + math.pi) % TWO_PI - math.pi))
    steps = np.hypot(np.array(dxs), np.array(dys)).tolist() if dxs else []
    top = max(m.max_curvature for m in own)
    for ds, dth in zip(steps, turns, strict=True):
        kappa = dth / ds if ds > CURVATURE_EPS else (math.inf if dth > 1e-9 else 0.0)
        top = max(top, kappa)
    cusps = sum(m.cusps for m in own)
    changes: dict[int, bool] = {}  # row i -> its gear differs from row i - 1's
    for k in kept:
        start, end = parts[k].start, parts[k].end
        if 1 <= start <= n - 2:
            changes[start] = edges[count + k][3] != edges[k][3]
        if 1 <= end - 1 <= n - 2:
            changes[end - 1] = edges[3 * count + k][3] != edges[2 * count + k][3]
    cusps += sum(changes.values())
    length = sum(m.length for m in own) + sum(steps)
    return Measures(length, cusps, top, sum(m.heading_change for m in own) + sum(turns))
