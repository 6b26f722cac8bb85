"""The cell model of traffic (docs/traffic.md): a square grid over the plant, origin at the map
origin; which cells a vehicle's footprint, inflated by a margin plus half of each step's sweep,
touches at each pose of a path, and the resource id of a cell (``"<zone>/<i>,<j>"``)."""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from ..geometry import wrap_angle

#: Cell indices are packed into one int64 key: (i + KEY_OFFSET) * KEY_SPAN + (j + KEY_OFFSET).
KEY_OFFSET = 1 << 20
KEY_SPAN = 1 << 21


def convex_hull(points: np.ndarray) -> np.ndarray:
    """The counter-clockwise convex hull of (N, 2) points (monotone chain): the footprint the cells
    are computed from (a superset of a non-convex polygon, so the model stays conservative)."""
    pts = sorted(set(map(tuple, np.asarray(points, dtype=np.float64).tolist())))
    if len(pts) < 3:
        return np.array(pts, dtype=np.float64)

    def cross(o, a, b) -> float:
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    upper: list = []
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1], dtype=np.float64)


def step_sweeps(poses: np.ndarray, reach: float) -> np.ndarray:
    """An upper bound of how far any point of a body within ``reach`` of the reference point moves
    over each step (N - 1): the reference point's displacement plus ``reach`` times the heading change."""
    d = np.diff(poses[:, :2], axis=0)
    return np.hypot(d[:, 0], d[:, 1]) + reach * np.abs(wrap_angle(np.diff(poses[:, 2])))


#: Poses are sampled about this far apart (m of sweep) for the cells; the half sweep between two
#: samples inflates their footprints.
SAMPLE_SWEEP = 0.2


@dataclass(frozen=True)
class Samples:
    """The poses the cells are computed at: their indices in the path, the index of the sample before
    and after each (itself at the ends), and each one's inflation (m)."""

    index: np.ndarray
    prev: np.ndarray
    next: np.ndarray
    radii: np.ndarray


def sample_poses(poses: np.ndarray, hull: np.ndarray, margin_m: float, keep: Iterable[int] = (),
                 spacing: float = SAMPLE_SWEEP) -> Samples:
    """Every pose in ``keep``, the first and last, and poses at least ``spacing`` of sweep apart.
    Between two samples every point of the body moves along a curve no longer than the summed
    sweep L of the steps between them, so it stays within L / 2 of its place at one of them: each
    sample's footprint is inflated by ``margin_m`` plus half the larger sweep to its neighbours."""
    n = len(poses)
    if n < 2:
        z = np.zeros(n, dtype=np.int64)
        return Samples(z, z, z, np.full(n, margin_m))
    reach = float(np.max(np.hypot(hull[:, 0], hull[:, 1])))
    swept = np.concatenate(([0.0], np.cumsum(step_sweeps(poses, reach))))
    marks = np.floor(swept / spacing).astype(np.int64)
    chosen = np.zeros(n, dtype=bool)
    chosen[0] = chosen[-1] = True
    chosen[1:] |= marks[1:] != marks[:-1]
    chosen[np.asarray(list(keep), dtype=np.int64)] = True
    index = np.flatnonzero(chosen)
    gaps = 0.5 * np.diff(swept[index])
    radii = np.zeros(len(index))
    radii[:-1] = gaps
    radii[1:] = np.maximum(radii[1:], gaps)
    prev = np.r_[index[0], index[:-1]]
    nxt = np.r_[index[1:], index[-1]]
    return Samples(index, prev, nxt, radii + margin_m)


@njit(cache=True, nogil=True)
def _touched(poses: np.ndarray, hull: np.ndarray, radii: np.ndarray, ox: float, oy: float, size: float
             ) -> tuple[np.ndarray, np.ndarray]:
    """(pose index, cell key) of every cell whose square comes within ``radii[k]`` of the convex
    ``hull`` placed at pose k: a separating-axis test of the hull against the square grown by the
    radius on every side (a superset of the square's radius neighbourhood)."""
    n = poses.shape[0]
    m = hull.shape[0]
    cap = 1024
    out_k = np.empty(cap, dtype=np.int64)
    out_key = np.empty(cap, dtype=np.int64)
    count = 0
    world = np.empty((m, 2))
    normals = np.empty((m, 2))
    for k in range(n):
        c = math.cos(poses[k, 2])
        s = math.sin(poses[k, 2])
        for v in range(m):
            world[v, 0] = poses[k, 0] + c * hull[v, 0] - s * hull[v, 1]
            world[v, 1] = poses[k, 1] + s * hull[v, 0] + c * hull[v, 1]
        for v in range(m):
            w = (v + 1) % m
            ex = world[w, 0] - world[v, 0]
            ey = world[w, 1] - world[v, 1]
            norm = math.sqrt(ex * ex + ey * ey)
            normals[v, 0] = ey / max(norm, 1e-12)
            normals[v, 1] = -ex / max(norm, 1e-12)
        r = radii[k]
        x0 = x1 = world[0, 0]
        y0 = y1 = world[0, 1]
        for v in range(1, m):
            x0 = min(x0, world[v, 0])
            x1 = max(x1, world[v, 0])
            y0 = min(y0, world[v, 1])
            y1 = max(y1, world[v, 1])
        x0 -= r
        x1 += r
        y0 -= r
        y1 += r
        i0 = int(math.floor((x0 - ox) / size))
        i1 = int(math.floor((x1 - ox) / size))
        j0 = int(math.floor((y0 - oy) / size))
        j1 = int(math.floor((y1 - oy) / size))
        for i in range(i0, i1 + 1):
            sx0 = ox + i * size - r
            sx1 = ox + (i + 1) * size + r
            for j in range(j0, j1 + 1):
                sy0 = oy + j * size - r
                sy1 = oy + (j + 1) * size + r
                separated = False
                for v in range(m):  # the hull's edge normals (the square's own axes: the bounding box above)
                    nx = normals[v, 0]
                    ny = normals[v, 1]
                    edge = world[v, 0] * nx + world[v, 1] * ny
                    low = min(sx0 * nx, sx1 * nx) + min(sy0 * ny, sy1 * ny)
                    if low > edge:
                        separated = True
                        break
                if separated:
                    continue
                if count == cap:
                    cap *= 2
                    grown_k = np.empty(cap, dtype=np.int64)
                    grown_key = np.empty(cap, dtype=np.int64)
                    grown_k[:count] = out_k[:count]
                    grown_key[:count] = out_key[:count]
                    out_k = grown_k
                    out_key = grown_key
                out_k[count] = k
                out_key[count] = (i + 1048576) * 2097152 + (j + 1048576)
                count += 1
    return out_k[:count], out_key[:count]


def unpack_key(key: int) -> tuple[int, int]:
    """The cell indices (i, j) of a packed key."""
    return key // KEY_SPAN - KEY_OFFSET, key % KEY_SPAN - KEY_OFFSET


@dataclass
class CellGrid:
    """The traffic grid of one plant: cells of ``size`` m from the map origin, and the zone of each
    cell's centre (``area_of``, a callable ``(x, y) -> zone id or None``), remembered per cell."""

    size: float
    origin_x: float
    origin_y: float
    area_of: object = None
    _names: dict[int, str] = field(default_factory=dict, repr=False)

    @classmethod
    def of_plant(cls, plant, size: float) -> CellGrid:
        """The grid of a loaded ``corridor.core.plant.Plant`` (zones name the cells)."""
        return cls(float(size), float(plant.grid.origin_x), float(plant.grid.origin_y),
                   plant.area_of if plant.zones else None)

    def touched(self, poses: np.ndarray, footprint: np.ndarray, samples: Samples
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(pose index, previous sample's pose index, next sample's pose index, cell key) rows: the
        cells the convex hull of ``footprint`` (vehicle frame), inflated by each sample's radius,
        touches at each sampled pose."""
        hull = np.ascontiguousarray(convex_hull(footprint))
        rows = np.ascontiguousarray(np.asarray(poses, dtype=np.float64)[samples.index, :3])
        k, keys = _touched(rows, hull, np.ascontiguousarray(samples.radii, dtype=np.float64),
                           self.origin_x, self.origin_y, self.size)
        return samples.index[k], samples.prev[k], samples.next[k], keys

    def name(self, key: int) -> str:
        """The resource id of a cell: ``"<zone>/<i>,<j>"``, zone ``free`` outside every zone."""
        found = self._names.get(key)
        if found is None:
            i, j = unpack_key(int(key))
            zone = None
            if self.area_of is not None:
                zone = self.area_of(self.origin_x + (i + 0.5) * self.size, self.origin_y + (j + 0.5) * self.size)
            found = self._names[key] = f"{zone or 'free'}/{i},{j}"
        return found

    def names_known(self) -> dict[int, str]:
        """The names given so far, by cell key (read-only for callers: a fast path of ``name``)."""
        return self._names

    def square(self, key: int) -> tuple[float, float, float]:
        """(x0, y0, size) of a cell's square."""
        i, j = unpack_key(int(key))
        return self.origin_x + i * self.size, self.origin_y + j * self.size, self.size


def cell_spans(keys: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per distinct cell key, the smallest ``lo`` and largest ``hi`` of its rows."""
    if len(keys) == 0:
        return keys, lo, hi
    order = np.argsort(keys, kind="stable")
    k = keys[order]
    starts = np.flatnonzero(np.r_[True, k[1:] != k[:-1]])
    return k[starts], np.minimum.reduceat(lo[order], starts), np.maximum.reduceat(hi[order], starts)


def path_cell_windows(grid: CellGrid, poses: np.ndarray, footprint: np.ndarray, t: np.ndarray, margin_m: float
                      ) -> dict[str, tuple[float, float]]:
    """Per resource, [first, last]: the times the inflated footprint touches the cell over the
    timed poses (a sample's cells count from the previous sample's time to the next one's)."""
    samples = sample_poses(poses, convex_hull(footprint), margin_m)
    _, prev, nxt, keys = grid.touched(poses, footprint, samples)
    cells, first, last = cell_spans(keys, t[prev], t[nxt])
    return {grid.name(c): (float(a), float(b)) for c, a, b in zip(cells.tolist(), first.tolist(), last.tolist(),
                                                                    strict=True)}


@njit(cache=True, nogil=True)
def merge_sorted(keys: np.ndarray, starts: np.ndarray, ends: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Intervals sorted by (key, start) merged per key where they overlap or touch."""
    n = keys.shape[0]
    out_k = np.empty(n, dtype=np.int64)
    out_s = np.empty(n)
    out_e = np.empty(n)
    c = -1
    for i in range(n):
        if c >= 0 and out_k[c] == keys[i] and starts[i] <= out_e[c]:
            if ends[i] > out_e[c]:
                out_e[c] = ends[i]
        else:
            c += 1
            out_k[c] = keys[i]
            out_s[c] = starts[i]
            out_e[c] = ends[i]
    return out_k[: c + 1], out_s[: c + 1], out_e[: c + 1]
