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


def combined_measures(poses: np.ndarray, parts: list[PathPart], own: list[Measures]) -> Measures:
    """The measures of the whole path from its parts' own measures (``own[i]`` of ``parts[i]``,
    which partition ``poses``) and the joints between them: ``path_metrics``' values. The joints
    are a few rows: read as Python floats, with numpy's formulas (``np.hypot``, the same wrap)."""
    n = len(poses)
    if n < 2:
        return Measures(0.0, 0, 0.0, 0.0)
    parts = [p for p in parts if p.end > p.start]  # an empty part has no rows and adds no joint
    wanted = sorted({r for p in parts for r in (p.start - 1, p.start, p.end - 2, p.end - 1) if 0 <= r < n})
    row = dict(zip(wanted, poses[wanted].tolist(), strict=True))
    dxs, dys, turns = [], [], []
    for part in parts[1:]:
        (x0, y0, th0, _), (x1, y1, th1, _) = row[part.start - 1], row[part.start]
        dxs.append(x1 - x0)
        dys.append(y1 - y0)
        turns.append(abs((th1 - th0 + math.pi) % TWO_PI - math.pi))
    steps = np.hypot(np.array(dxs), np.array(dys)).tolist() if dxs else []
    top = max(m.max_curvature for m in own)
    for ds, dth in zip(steps, turns, strict=True):
        kappa = dth / ds if ds > CURVATURE_EPS else (math.inf if dth > 1e-9 else 0.0)
        top = max(top, kappa)
    cusps = sum(m.cusps for m in own)
    for i in {i for p in parts for i in (p.start, p.end - 1) if 1 <= i <= n - 2}:
        cusps += row[i][3] != row[i - 1][3]
    length = sum(m.length for m in own) + sum(steps)
    return Measures(length, cusps, top, sum(m.heading_change for m in own) + sum(turns))
