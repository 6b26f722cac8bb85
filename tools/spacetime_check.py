"""An outside space-time check of timed plans (issue 25), independent of the reservation cells.

Each vehicle's timeline is its timed plans in order (``TimedTrack``): it stands at its first
plan's start from the check's first instant until that plan's first timed pose, follows the
timed poses (positions interpolated linearly, the heading the short way round), and stands at
each goal until its next plan's first pose time (after its last plan: to the check's end). Every
pair of footprints is tested every ``step`` seconds: a broad phase by bounding circles (about the
footprint corners' mean; per sample a sort and sweep of the circles along x), then an exact
separating-axis test of the two convex footprints (closed sets: touching counts). The pair tests
run in a numba kernel of this module (``kernel="numba"``, the default) or in numpy over every
pair (``kernel="numpy"``, the reference the kernel is tested against); both find the same pairs.
Nothing here uses the scheduler's cell model.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import njit

#: Samples per chunk (bounds the memory: chunk x vehicles poses; numpy: chunk x vehicles^2 distances).
CHUNK = 512
KERNELS = ("numba", "numpy")


@dataclass(frozen=True)
class TimedTrack:
    """One timed plan of ``vehicle``: poses (N, >=3: x, y, theta[, gear]) and their times t (N,),
    non-decreasing, seconds (any common origin)."""

    vehicle: str
    poses: np.ndarray
    t: np.ndarray

    def __post_init__(self) -> None:
        poses = np.asarray(self.poses, dtype=np.float64)
        t = np.asarray(self.t, dtype=np.float64).reshape(-1)
        if poses.ndim != 2 or poses.shape[1] < 3 or len(poses) == 0:
            raise ValueError(f"poses of vehicle {self.vehicle}: must be an (N, 3 or 4) array, got {poses.shape}")
        if len(t) != len(poses):
            raise ValueError(f"t of vehicle {self.vehicle}: {len(t)} times for {len(poses)} poses")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(poses[:, :3]))):
            raise ValueError(f"track of vehicle {self.vehicle}: poses and times must be finite")
        if np.any(np.diff(t) < 0):
            raise ValueError(f"t of vehicle {self.vehicle}: must be non-decreasing")
        object.__setattr__(self, "poses", poses[:, :3])
        object.__setattr__(self, "t", t)


@dataclass(frozen=True)
class Overlap:
    """Footprints of vehicles ``a`` and ``b`` overlap at every sample from ``start`` to ``end``
    (one run of consecutive samples); ``where``: the two reference points at ``start``."""

    a: str
    b: str
    start: float
    end: float
    where: tuple[tuple[float, float], tuple[float, float]]


def convex_hull(points: np.ndarray) -> np.ndarray:
    """The counter-clockwise convex hull of 2-D ``points`` (monotone chain)."""
    pts = sorted({(float(x), float(y)) for x, y in np.asarray(points, dtype=np.float64)})
    if len(pts) < 3:
        raise ValueError("footprint: needs at least 3 distinct points")

    def cross(o: tuple, a: tuple, b: tuple) -> float:
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list[tuple] = []
    upper: list[tuple] = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1])


def footprint_polygon(footprint: Any) -> np.ndarray:
    """The convex footprint (M, 2) in the vehicle frame: of a ``Vehicle`` (its unpadded footprint)
    or of an array of points; a non-convex footprint is replaced by its hull (conservative)."""
    points = getattr(footprint, "footprint", footprint)
    return convex_hull(np.asarray(points, dtype=np.float64))


def _timeline(tracks: list[TimedTrack]) -> tuple[np.ndarray, np.ndarray]:
    """One vehicle's plans joined into one (t, poses) timeline: a goal pose is repeated at the
    next plan's first time, so interpolation stands there until then."""
    times: list[np.ndarray] = []
    poses: list[np.ndarray] = []
    for k, track in enumerate(tracks):
        if k:
            times.append(track.t[:1])
            poses.append(tracks[k - 1].poses[-1:])
        times.append(track.t)
        poses.append(track.poses)
    return np.concatenate(times), np.concatenate(poses)


def poses_at(t: np.ndarray, poses: np.ndarray, when: np.ndarray) -> np.ndarray:
    """Poses (len(when), 3) on the timeline (t, poses): standing before its first and after its
    last time, linear between timed poses (the heading the short way round); at repeated times
    the latest pose counts."""
    idx = np.clip(np.searchsorted(t, when, side="right") - 1, 0, len(t) - 1)
    nxt = np.minimum(idx + 1, len(t) - 1)
    dt = t[nxt] - t[idx]
    frac = np.where(dt > 0, (when - t[idx]) / np.where(dt > 0, dt, 1.0), 0.0)
    frac = np.clip(frac, 0.0, 1.0)
    a, b = poses[idx], poses[nxt]
    turn = np.remainder(b[:, 2] - a[:, 2] + np.pi, 2 * np.pi) - np.pi
    out = a + (b - a) * frac[:, None]
    out[:, 2] = a[:, 2] + turn * frac
    return out


def placed(polygon: np.ndarray, poses: np.ndarray) -> np.ndarray:
    """The footprint ``polygon`` (M, 2) placed at each pose (K, 3): world corners (K, M, 2)."""
    c, s = np.cos(poses[:, 2])[:, None], np.sin(poses[:, 2])[:, None]
    x = poses[:, :1] + c * polygon[None, :, 0] - s * polygon[None, :, 1]
    y = poses[:, 1:2] + s * polygon[None, :, 0] + c * polygon[None, :, 1]
    return np.stack([x, y], axis=-1)


def polygons_overlap(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Whether convex polygons a[k] and b[k] (K, M, 2, counter-clockwise) share a point: no edge
    normal of either separates their projections (separating-axis theorem)."""
    edges = np.concatenate([np.roll(a, -1, axis=1) - a, np.roll(b, -1, axis=1) - b], axis=1)
    normals = np.stack([edges[..., 1], -edges[..., 0]], axis=-1)  # (K, 2M, 2)
    pa = np.einsum("kad,kmd->kam", normals, a)  # (K, 2M axes, M corners)
    pb = np.einsum("kad,kmd->kam", normals, b)
    separated = (pa.max(axis=2) < pb.min(axis=2)) | (pb.max(axis=2) < pa.min(axis=2))
    return ~separated.any(axis=1)


def overlaps(tracks: Sequence[TimedTrack], footprint: Any, step: float = 0.05, kernel: str = "numba"
             ) -> list[Overlap]:
    """Every run of samples (every ``step`` s from the first to the last timed pose of all
    tracks) at which two vehicles' footprints overlap; tracks of one vehicle are its plans, taken
    in order of their first time. ``footprint``: a ``Vehicle`` or (M, 2) points, one for all.
    ``kernel``: ``numba`` (sort and sweep per sample) or ``numpy`` (every pair), same result."""
    if not step > 0:
        raise ValueError(f"step: must be > 0, got {step}")
    if kernel not in KERNELS:
        raise ValueError(f"kernel: must be one of {', '.join(KERNELS)}, got {kernel!r}")
    polygon = footprint_polygon(footprint)
    centre = polygon.mean(axis=0)  # bounding circles about the corners' mean, not the reference point
    radius = float(np.max(np.hypot(polygon[:, 0] - centre[0], polygon[:, 1] - centre[1])))
    by_vehicle: dict[str, list[TimedTrack]] = {}
    for track in tracks:
        by_vehicle.setdefault(track.vehicle, []).append(track)
    names = sorted(by_vehicle)
    if len(names) < 2:
        return []
    lines = [_timeline(sorted(by_vehicle[v], key=lambda tr: float(tr.t[0]))) for v in names]
    t0 = min(float(t[0]) for t, _ in lines)
    t1 = max(float(t[-1]) for t, _ in lines)
    samples = t0 + step * np.arange(int(np.floor((t1 - t0) / step + 1e-9)) + 1)
    pair_hits = _hits_numba if kernel == "numba" else _hits_numpy
    rows: list[np.ndarray] = []  # (sample, i, j, xa, ya, xb, yb) of every overlapping pair and sample
    for lo in range(0, len(samples), CHUNK):
        at = np.stack([poses_at(t, p, samples[lo : lo + CHUNK]) for t, p in lines], axis=1)  # (S, V, 3)
        s_idx, i_idx, j_idx = pair_hits(at, polygon, centre, radius)
        if len(s_idx):
            pa, pb = at[s_idx, i_idx], at[s_idx, j_idx]
            rows.append(np.column_stack([lo + s_idx, i_idx, j_idx, pa[:, :2], pb[:, :2]]))
    found: list[Overlap] = []
    if not rows:
        return found
    table = np.concatenate(rows)
    if len(table) == 0:
        return found
    order = np.lexsort((table[:, 0], table[:, 2], table[:, 1]))
    table = table[order]
    sample, pair = table[:, 0].astype(np.int64), table[:, 1] * len(names) + table[:, 2]
    starts = np.flatnonzero(np.r_[True, (np.diff(pair) != 0) | (np.diff(sample) != 1)])
    ends = np.r_[starts[1:], len(table)] - 1
    for a, b in zip(starts.tolist(), ends.tolist(), strict=True):
        row = table[a]
        where = ((float(row[3]), float(row[4])), (float(row[5]), float(row[6])))
        found.append(Overlap(names[int(row[1])], names[int(row[2])], float(samples[sample[a]]),
                             float(samples[sample[b]]), where))
    found.sort(key=lambda o: (o.start, o.a, o.b))
    return found


def _hits_numpy(at: np.ndarray, polygon: np.ndarray, centre: np.ndarray, radius: float
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(sample, i, j), i < j, of every overlapping pair of the poses ``at`` (S, V, 3): bounding
    circles of every pair, then the separating-axis test of the near ones (numpy, all pairs)."""
    c, s = np.cos(at[..., 2]), np.sin(at[..., 2])
    cx = at[..., 0] + c * centre[0] - s * centre[1]
    cy = at[..., 1] + s * centre[0] + c * centre[1]
    near = np.hypot(cx[:, :, None] - cx[:, None, :], cy[:, :, None] - cy[:, None, :]) <= 2 * radius + 1e-9
    s_idx, i_idx, j_idx = np.nonzero(np.triu(near, k=1))
    if len(s_idx) == 0:
        return s_idx, i_idx, j_idx
    hit = polygons_overlap(placed(polygon, at[s_idx, i_idx]), placed(polygon, at[s_idx, j_idx]))
    return s_idx[hit], i_idx[hit], j_idx[hit]


def _hits_numba(at: np.ndarray, polygon: np.ndarray, centre: np.ndarray, radius: float
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """As ``_hits_numpy``, in the numba kernel (sort and sweep of the circles per sample)."""
    found = _pair_kernel(np.ascontiguousarray(at, dtype=np.float64), np.ascontiguousarray(polygon, dtype=np.float64),
                         float(centre[0]), float(centre[1]), float(radius))
    order = np.lexsort((found[:, 2], found[:, 1], found[:, 0]))  # the numpy kernel's order
    found = found[order]
    return found[:, 0], found[:, 1], found[:, 2]


@njit(cache=True, nogil=True)
def _separated(a: np.ndarray, b: np.ndarray, m: int) -> bool:
    """Whether an edge normal of convex polygon ``a`` (m, 2) separates the projections of ``a`` and
    ``b`` (strictly: touching is not separated)."""
    for v in range(m):
        w = (v + 1) % m
        nx = a[w, 1] - a[v, 1]
        ny = -(a[w, 0] - a[v, 0])
        amin = amax = a[0, 0] * nx + a[0, 1] * ny
        bmin = bmax = b[0, 0] * nx + b[0, 1] * ny
        for u in range(1, m):
            pa = a[u, 0] * nx + a[u, 1] * ny
            pb = b[u, 0] * nx + b[u, 1] * ny
            amin, amax = min(amin, pa), max(amax, pa)
            bmin, bmax = min(bmin, pb), max(bmax, pb)
        if amax < bmin or bmax < amin:
            return True
    return False


@njit(cache=True, nogil=True)
def _place(pose: np.ndarray, polygon: np.ndarray, into: np.ndarray) -> None:
    """``polygon`` placed at ``pose`` (x, y, theta), written to ``into`` (as ``placed``)."""
    c, sn = math.cos(pose[2]), math.sin(pose[2])
    for u in range(polygon.shape[0]):
        into[u, 0] = pose[0] + c * polygon[u, 0] - sn * polygon[u, 1]
        into[u, 1] = pose[1] + sn * polygon[u, 0] + c * polygon[u, 1]


@njit(cache=True, nogil=True)
def _pair_kernel(at: np.ndarray, polygon: np.ndarray, ox: float, oy: float, radius: float) -> np.ndarray:
    """(sample, i, j) rows, i < j, of the overlapping footprints at each sample of ``at`` (S, V, 3):
    the bounding circles sorted by x and swept (pairs within 2 radius + 1e-9 along x, then by
    distance), then both polygons placed and tested on every edge normal of either."""
    n_s, n_v = at.shape[0], at.shape[1]
    m = polygon.shape[0]
    reach = 2.0 * radius + 1e-9
    cx = np.empty(n_v)
    cy = np.empty(n_v)
    out = np.empty((1024, 3), dtype=np.int64)
    count = 0
    pa = np.empty((m, 2))
    pb = np.empty((m, 2))
    for s in range(n_s):
        for v in range(n_v):
            c, sn = math.cos(at[s, v, 2]), math.sin(at[s, v, 2])
            cx[v] = at[s, v, 0] + c * ox - sn * oy
            cy[v] = at[s, v, 1] + sn * ox + c * oy
        order = np.argsort(cx)
        for p in range(n_v):
            i = order[p]
            for q in range(p + 1, n_v):
                j = order[q]
                if cx[j] - cx[i] > reach:
                    break
                if math.hypot(cx[i] - cx[j], cy[i] - cy[j]) > reach:
                    continue
                _place(at[s, i], polygon, pa)
                _place(at[s, j], polygon, pb)
                if _separated(pa, pb, m) or _separated(pb, pa, m):
                    continue
                if count == out.shape[0]:
                    grown = np.empty((2 * count, 3), dtype=np.int64)
                    grown[:count] = out
                    out = grown
                out[count, 0] = s
                out[count, 1] = min(i, j)
                out[count, 2] = max(i, j)
                count += 1
    return out[:count]
