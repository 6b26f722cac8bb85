"""The traffic tests' view of the outside space-time check (``corridor.tools.spacetime_check``, no
cells, no margins, no code of the scheduler): plans as the wire returns them (times per pose and
waits ``(index, start, duration)``), turned into the check's timelines; and ``cells_under``, the
cells a footprint covers found with the check's separating-axis test, for the cell model's tests."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from corridor.tools import spacetime_check
from corridor.tools.spacetime_check import Overlap, polygons_overlap

__all__ = ["Overlap", "TimedTrack", "cells_under", "overlaps", "poses_at", "world_polygon"]


@dataclass(frozen=True)
class TimedTrack:
    """One timed plan of a vehicle: poses (N, >=3), times (N) and waits ``(index, start, duration)``."""

    poses: np.ndarray
    t: np.ndarray
    waits: tuple[tuple[int, float, float], ...] = ()

    def knots(self) -> tuple[np.ndarray, np.ndarray]:
        """Times and poses the vehicle passes, a wait pose twice (arrival, then departure)."""
        times, poses = list(self.t), list(np.asarray(self.poses)[:, :3])
        for index, start, _duration in sorted(self.waits, reverse=True):
            times.insert(index, start)
            poses.insert(index, np.asarray(self.poses)[index, :3])
        return np.array(times, dtype=np.float64), np.array(poses, dtype=np.float64)

    def checked(self, vehicle: str) -> spacetime_check.TimedTrack:
        """The plan as the outside check's track of ``vehicle``."""
        t, poses = self.knots()
        return spacetime_check.TimedTrack(vehicle, poses, t)


def poses_at(tracks: Sequence[TimedTrack], times: np.ndarray) -> np.ndarray:
    """(len(times), 3) poses of one vehicle driving ``tracks`` one after the other (standing at
    each goal until the next plan's first time), as the outside check places it."""
    knots = [tr.knots() for tr in tracks]
    t = np.concatenate([k[0] for k in knots])
    poses = np.concatenate([k[1] for k in knots])
    return spacetime_check.poses_at(t, poses, np.asarray(times, dtype=np.float64))


def world_polygon(polygon: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """A vehicle-frame polygon placed at ``pose`` (x, y, theta)."""
    row = np.asarray(pose, dtype=np.float64)[None, :3]
    return spacetime_check.placed(np.asarray(polygon, dtype=np.float64), row)[0]


def overlaps(vehicles: dict[str, Sequence[TimedTrack]], polygon: np.ndarray, step: float = 0.05) -> list[Overlap]:
    """Every run of samples (every ``step`` s) at which two vehicles' footprints overlap."""
    tracks = [tr.checked(name) for name, plans in vehicles.items() for tr in plans]
    return spacetime_check.overlaps(tracks, polygon, step)


def cells_under(polygon: np.ndarray, grid) -> list[str]:
    """Names (``"<zone>/<i>,<j>"``) of the grid cells whose squares the world polygon overlaps,
    found with the separating-axis test of the outside check (no code of the cell model but the
    naming rule)."""
    (x0, y0), (x1, y1) = polygon.min(axis=0), polygon.max(axis=0)
    size = grid.size
    hull = spacetime_check.convex_hull(polygon)
    out = []
    for i in range(math.floor((x0 - grid.origin_x) / size), math.floor((x1 - grid.origin_x) / size) + 1):
        for j in range(math.floor((y0 - grid.origin_y) / size), math.floor((y1 - grid.origin_y) / size) + 1):
            sx, sy = grid.origin_x + i * size, grid.origin_y + j * size
            square = np.array([[sx, sy], [sx + size, sy], [sx + size, sy + size], [sx, sy + size]])
            if polygons_overlap(hull[None], square[None])[0]:
                zone = grid.area_of(sx + size / 2, sy + size / 2) if grid.area_of else None
                out.append(f"{zone or 'free'}/{i},{j}")
    return out
