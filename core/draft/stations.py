"""Station entry and exit fitting: a straight approach along the docking heading, reverse in and
forward out (``reverse: true``, the default: the load handling is at the back) or forward in and
reverse out, shortened until its swept footprint is free."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..bezier import Bezier
from ..collision import CollisionChecker
from ..errors import InputError

Pose = tuple[float, float, float]


@dataclass(frozen=True)
class StationSpec:
    """A station of ``--stations``: docking pose, whether it is entered in reverse, optional name
    and approach length (m, default 1.5 vehicle lengths)."""

    id: str
    pose: Pose
    reverse: bool = True
    name: str = ""
    approach: float | None = None


@dataclass(frozen=True)
class FittedStation:
    """Entry and exit control points of a station; ``outer`` is the attachment (= detachment) point."""

    spec: StationSpec
    outer: tuple[float, float]
    length: float


def fit_station(spec: StationSpec, checker: CollisionChecker, spacing: float, in_zone) -> FittedStation:
    """The longest free straight approach of at most the requested length (>= 0.3 m) whose outer
    end lies in a zone; InputError naming the station when there is none."""
    x, y, th = spec.pose
    if not checker.pose_free(x, y, th):
        raise InputError(f"stations[{spec.id}].pose", list(spec.pose), "the vehicle collides at the docking pose")
    fp = checker.vehicle.footprint
    length = spec.approach or 1.5 * float(np.max(fp[:, 0]) - np.min(fp[:, 0]))
    # the approach leaves the dock along the vehicle's front for a reverse docking, its back otherwise
    sign = 1.0 if spec.reverse else -1.0
    ux, uy = sign * math.cos(th), sign * math.sin(th)
    while length >= 0.3:
        ox, oy = x + length * ux, y + length * uy
        curve = Bezier(np.array([[x, y], [ox, oy]]), 1)
        poses = curve.sample(spacing)
        poses[:, 2] = th
        if in_zone(ox, oy) and checker.path_free(poses):
            return FittedStation(spec, (ox, oy), length)
        length *= 0.8
    raise InputError(
        f"stations[{spec.id}].pose",
        list(spec.pose),
        f"no free straight approach of >= 0.3 m {'in front of' if spec.reverse else 'behind'} the docking pose "
        "ending inside a zone",
    )
