"""Bezier curves of any degree >= 1: evaluation, derivatives, curvature, sampling as poses.

Convention: a segment driven ``forward`` has the vehicle heading along the curve tangent; one
driven in ``reverse`` has heading = tangent + pi and direction -1 on every sampled pose.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .errors import InputError


def _binomials(n: int) -> np.ndarray:
    return np.array([math.comb(n, i) for i in range(n + 1)], dtype=np.float64)


def _bernstein(n: int, t: np.ndarray) -> np.ndarray:
    """(len(t), n+1) Bernstein basis values."""
    t = np.asarray(t, dtype=np.float64)[:, None]
    i = np.arange(n + 1)[None, :]
    return _binomials(n)[None, :] * t**i * (1.0 - t) ** (n - i)


def derivative_points(ctrl: np.ndarray) -> np.ndarray:
    """Control points of the hodograph (the first derivative curve, degree n-1)."""
    n = len(ctrl) - 1
    return n * (ctrl[1:] - ctrl[:-1])


def evaluate(ctrl: np.ndarray, t: np.ndarray | float, order: int = 0) -> np.ndarray:
    """Points (or ``order``-th derivatives) of the curve at parameters ``t`` in [0, 1]; (len(t), 2)."""
    pts = np.asarray(ctrl, dtype=np.float64)
    for _ in range(order):
        if len(pts) < 2:
            return np.zeros((np.size(t), 2))
        pts = derivative_points(pts)
    tt = np.atleast_1d(np.asarray(t, dtype=np.float64))
    return _bernstein(len(pts) - 1, tt) @ pts


def curvature(ctrl: np.ndarray, t: np.ndarray | float) -> np.ndarray:
    """Signed curvature (1/m, positive = turning left along the curve) at parameters ``t``."""
    d1 = evaluate(ctrl, t, 1)
    d2 = evaluate(ctrl, t, 2)
    cross = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]
    speed = np.hypot(d1[:, 0], d1[:, 1])
    with np.errstate(divide="ignore", invalid="ignore"):
        kappa = cross / speed**3
    return np.where(speed > 1e-12, kappa, 0.0)


@dataclass(frozen=True)
class Bezier:
    """A planar Bezier curve with a driving direction (+1 forward, -1 reverse)."""

    control_points: np.ndarray
    direction: int = 1
    _table: tuple[np.ndarray, np.ndarray] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        pts = np.asarray(self.control_points, dtype=np.float64)
        if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) < 2:
            raise InputError("control_points", self.control_points, "need at least 2 points [x, y] (degree >= 1)")
        if not np.all(np.isfinite(pts)):
            raise InputError("control_points", self.control_points, "must be finite numbers")
        if self.direction not in (1, -1):
            raise InputError("direction", self.direction, "must be +1 (forward) or -1 (reverse)")
        object.__setattr__(self, "control_points", pts)
        # Dense arc-length table s(t), used to sample at a fixed spacing.
        chord = float(np.sum(np.hypot(*np.diff(pts, axis=0).T)))
        count = int(min(20000, max(64, 40 * self.degree, chord / 0.005)))
        t = np.linspace(0.0, 1.0, count + 1)
        xy = evaluate(pts, t)
        s = np.concatenate(([0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))))
        object.__setattr__(self, "_table", (t, s))

    @property
    def degree(self) -> int:
        return len(self.control_points) - 1

    @property
    def length(self) -> float:
        """Arc length (m)."""
        return float(self._table[1][-1])

    def point(self, t: float) -> np.ndarray:
        return evaluate(self.control_points, t)[0]

    def tangent_angle(self, t: np.ndarray | float) -> np.ndarray:
        """Direction of motion along the curve at ``t`` (the tangent), robust at repeated control points."""
        tt = np.atleast_1d(np.asarray(t, dtype=np.float64))
        d = evaluate(self.control_points, tt, 1)
        bad = np.hypot(d[:, 0], d[:, 1]) < 1e-9
        if np.any(bad):
            # Where the derivative vanishes, look a tiny step inwards along the curve.
            inward = np.where(tt[bad] < 0.5, tt[bad] + 1e-6, tt[bad] - 1e-6)
            sign = np.where(tt[bad] < 0.5, 1.0, -1.0)[:, None]
            d[bad] = (evaluate(self.control_points, inward) - evaluate(self.control_points, tt[bad])) * sign
        return np.arctan2(d[:, 1], d[:, 0])

    def heading(self, t: np.ndarray | float) -> np.ndarray:
        """Vehicle heading at ``t``: the tangent for forward, tangent + pi for reverse, in (-pi, pi]."""
        ang = self.tangent_angle(t)
        if self.direction < 0:
            ang = ang + math.pi
        return np.arctan2(np.sin(ang), np.cos(ang))

    def start_pose(self) -> tuple[float, float, float]:
        p = self.control_points[0]
        return float(p[0]), float(p[1]), float(self.heading(0.0)[0])

    def end_pose(self) -> tuple[float, float, float]:
        p = self.control_points[-1]
        return float(p[0]), float(p[1]), float(self.heading(1.0)[0])

    def max_curvature(self, samples: int = 0) -> float:
        """Largest |curvature| (1/m) over a dense parameter grid."""
        n = samples or max(400, 100 * self.degree)
        return float(np.max(np.abs(curvature(self.control_points, np.linspace(0.0, 1.0, n + 1)))))

    def params_at_lengths(self, s: np.ndarray) -> np.ndarray:
        t_tab, s_tab = self._table
        return np.interp(s, s_tab, t_tab)

    def sample(self, spacing: float) -> np.ndarray:
        """(N, 4) poses (x, y, theta, direction) at arc-length spacing <= ``spacing``, both ends included."""
        if not spacing > 0:
            raise InputError("spacing", spacing, "must be > 0")
        n = max(1, math.ceil(self.length / spacing - 1e-9))
        t = self.params_at_lengths(np.linspace(0.0, self.length, n + 1))
        t[0], t[-1] = 0.0, 1.0
        xy = evaluate(self.control_points, t)
        xy[0], xy[-1] = self.control_points[0], self.control_points[-1]
        out = np.empty((len(t), 4))
        out[:, :2] = xy
        out[:, 2] = self.heading(t)
        out[:, 3] = float(self.direction)
        return out
