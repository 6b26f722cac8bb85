"""An independent space-time check of timed plans for the traffic tests: no cells, no margins.
Each vehicle stands at its start until its first timed pose, follows its timed poses (linearly
interpolated, standing through each wait), stands at each goal until its next plan's first pose
time (for ever after its last plan); every pair of exact footprints is tested every ``step`` s
with a separating-axis test written here."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class TimedTrack:
    """One timed plan of a vehicle: poses (N, >=3), times (N) and waits ``(index, start, duration)``."""

    poses: np.ndarray
    t: np.ndarray
    waits: tuple[tuple[int, float, float], ...] = ()


def _knots(track: TimedTrack) -> tuple[np.ndarray, np.ndarray]:
    """Times and poses the vehicle passes, a wait pose twice (arrival, then departure)."""
    times, poses = list(track.t), list(np.asarray(track.poses)[:, :3])
    for index, start, _duration in sorted(track.waits, reverse=True):
        times.insert(index, start)
        poses.insert(index, np.asarray(track.poses)[index, :3])
    xyz = np.array(poses, dtype=np.float64)
    xyz[:, 2] = np.unwrap(xyz[:, 2])
    return np.array(times, dtype=np.float64), xyz


def poses_at(tracks: Sequence[TimedTrack], times: np.ndarray) -> np.ndarray:
    """(len(times), 3) poses of one vehicle driving ``tracks`` one after the other."""
    out = np.empty((len(times), 3))
    knots = [_knots(tr) for tr in tracks]
    out[:] = knots[0][1][0]
    for kt, kp in knots:
        inside = times >= kt[0]
        for c in range(3):
            out[inside, c] = np.interp(times[inside], kt, kp[:, c])
    return out


def _world(polygon: np.ndarray, pose: np.ndarray) -> np.ndarray:
    c, s = math.cos(pose[2]), math.sin(pose[2])
    return np.column_stack((pose[0] + c * polygon[:, 0] - s * polygon[:, 1],
                            pose[1] + s * polygon[:, 0] + c * polygon[:, 1]))


def convex_polygons_overlap(a: np.ndarray, b: np.ndarray) -> bool:
    """Separating-axis test of two convex polygons (touching counts as overlapping)."""
    for poly in (a, b):
        edges = np.roll(poly, -1, axis=0) - poly
        for nx, ny in np.column_stack((edges[:, 1], -edges[:, 0])):
            pa, pb = a @ (nx, ny), b @ (nx, ny)
            if pa.max() < pb.min() or pb.max() < pa.min():
                return False
    return True


@dataclass(frozen=True)
class Overlap:
    a: str
    b: str
    t: float


def overlaps(vehicles: dict[str, Sequence[TimedTrack]], polygon: np.ndarray, step: float = 0.05) -> list[Overlap]:
    """Every (pair, time) on the ``step`` grid at which two vehicles' footprints overlap."""
    names = sorted(vehicles)
    begin = min(tr[0].t[0] for tr in vehicles.values())
    end = max(tr[-1].t[-1] for tr in vehicles.values()) + 1.0
    times = np.arange(begin, end, step)
    at = {v: poses_at(vehicles[v], times) for v in names}
    centre = polygon.mean(axis=0)
    reach = float(np.max(np.hypot(*(polygon - centre).T)))
    found = []
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            ca = _centres(at[a], centre)
            cb = _centres(at[b], centre)
            near = np.flatnonzero(np.hypot(*(ca - cb).T) <= 2 * reach)
            for n in near.tolist():
                if convex_polygons_overlap(_world(polygon, at[a][n]), _world(polygon, at[b][n])):
                    found.append(Overlap(a, b, float(times[n])))
    return found


def _centres(poses: np.ndarray, centre: np.ndarray) -> np.ndarray:
    c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
    return np.column_stack((poses[:, 0] + c * centre[0] - s * centre[1], poses[:, 1] + s * centre[0] + c * centre[1]))
