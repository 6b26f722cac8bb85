"""Vehicle model: footprint polygon, padding, minimum turning radius, reverse allowed."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .errors import InputError, require_finite, require_positive
from .geometry import polygon_area


def pad_polygon(points: np.ndarray, padding: float) -> np.ndarray:
    """Offset a counter-clockwise polygon outwards by ``padding`` (mitred corners, conservative)."""
    if padding <= 0.0:
        return points.copy()
    n = len(points)
    padded = np.empty_like(points)
    for i in range(n):
        prev_pt, pt, next_pt = points[i - 1], points[i], points[(i + 1) % n]
        e1 = pt - prev_pt
        e2 = next_pt - pt
        n1 = np.array([e1[1], -e1[0]]) / np.hypot(*e1)
        n2 = np.array([e2[1], -e2[0]]) / np.hypot(*e2)
        bis = n1 + n2
        norm = np.hypot(*bis)
        if norm < 1e-9:
            padded[i] = pt + n1 * padding
            continue
        bis /= norm
        cos_half = max(float(np.dot(bis, n1)), 0.2)
        padded[i] = pt + bis * (padding / cos_half)
    return padded


@dataclass(frozen=True)
class Vehicle:
    """A car-like vehicle. Footprint vertices are in the vehicle frame (x forward, y left),
    relative to the reference point (e.g. the rear axle) whose pose the planner plans."""

    footprint: np.ndarray
    min_turning_radius: float
    allow_reverse: bool = True
    padding: float = 0.0
    name: str = "vehicle"
    collision_polygon: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        try:
            pts = np.asarray(self.footprint, dtype=np.float64)
        except (TypeError, ValueError):
            raise InputError("footprint", self.footprint, "must be a list of [x, y] numbers") from None
        if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) < 3:
            raise InputError("footprint", self.footprint, "must be a list of at least 3 [x, y] points")
        if not np.all(np.isfinite(pts)):
            raise InputError("footprint", self.footprint, "must contain finite numbers")
        area = polygon_area(pts)
        if abs(area) < 1e-9:
            raise InputError("footprint", self.footprint, "polygon has zero area")
        if area < 0:
            pts = pts[::-1].copy()
        require_positive("min_turning_radius", self.min_turning_radius)
        pad = require_finite("padding", self.padding)
        if pad < 0:
            raise InputError("padding", self.padding, "must be >= 0")
        object.__setattr__(self, "footprint", pts)
        object.__setattr__(self, "min_turning_radius", float(self.min_turning_radius))
        object.__setattr__(self, "padding", pad)
        object.__setattr__(self, "collision_polygon", pad_polygon(pts, pad))

    @classmethod
    def rectangle(
        cls,
        length: float,
        width: float,
        rear_overhang: float,
        min_turning_radius: float,
        *,
        allow_reverse: bool = True,
        padding: float = 0.0,
        name: str = "vehicle",
    ) -> Vehicle:
        """A rectangular footprint; ``rear_overhang`` is the distance from the rear edge to the
        reference point (so the front edge is at ``length - rear_overhang``)."""
        length = require_positive("length", length)
        width = require_positive("width", width)
        rear = require_finite("rear_overhang", rear_overhang)
        front = length - rear
        half = width / 2.0
        pts = np.array([[-rear, -half], [front, -half], [front, half], [-rear, half]])
        return cls(pts, min_turning_radius, allow_reverse, padding, name)

    @property
    def max_curvature(self) -> float:
        """1 / minimum turning radius."""
        return 1.0 / self.min_turning_radius

    @property
    def circumscribed_radius(self) -> float:
        """Largest distance of a (padded) footprint vertex from the reference point."""
        return float(np.max(np.hypot(self.collision_polygon[:, 0], self.collision_polygon[:, 1])))
