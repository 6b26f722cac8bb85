"""Collision checking of a vehicle footprint against an occupancy grid.

The exact test rasterises the (padded) footprint polygon at the continuous pose: for every grid
row the footprint overlaps, the column intervals it covers are computed from the polygon edges
clipped to the row band plus the polygon's spans on the band's border lines, and each interval is
tested in O(1) with per-row prefix sums of occupancy. A cell counts as hit when its square
intersects the polygon (touching included), and cells outside the grid count as occupied. A
distance transform gives a quick accept (the footprint's enclosing circle is clear) and a quick
reject (its inscribed circle holds an obstacle) before the exact test.

The continuous check interpolates between consecutive path poses so that no point of the
footprint moves more than half a cell between two exact tests.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from numba import njit

from .distance import obstacle_distance
from .errors import InCollisionError, InputError, OutOfMapError, require_finite
from .geometry import SQRT2, covering_circles_clear, point_segment_distance, wrap_angle_scalar
from .grid_map import GridMap
from .vehicle import Vehicle


def on_grid(grid: GridMap, x: float, y: float) -> bool:
    """``grid.contains(x, y)`` for any finite point: a point far off the grid (``x = 1e308``,
    whose cell index overflows) is simply outside."""
    lx, ly, _ = grid.world_to_local(x, y)
    return local_on_grid(grid, lx, ly)


def local_on_grid(grid: GridMap, lx: float, ly: float) -> bool:
    """``on_grid`` of the point whose local coordinates are ``lx, ly`` (``grid.world_to_local``):
    the cell test of ``grid.contains`` on them, without converting the point again (finite local
    coordinates come only from a finite world point, so its finiteness test is implied)."""
    res = grid.resolution
    rows, cols = grid.occupied.shape  # width_m = cols * res, height_m = rows * res
    if not (abs(lx) <= 2.0 * (cols * res) + 1.0 and abs(ly) <= 2.0 * (rows * res) + 1.0):
        return False  # also catches inf/nan after the frame change
    return 0 <= math.floor(ly / res) < rows and 0 <= math.floor(lx / res) < cols


@njit(cache=True, nogil=True)
def _row_prefix(occupied: np.ndarray) -> np.ndarray:
    rows, cols = occupied.shape
    prefix = np.zeros((rows, cols + 1), dtype=np.int32)
    for r in range(rows):
        acc = 0
        for c in range(cols):
            if occupied[r, c] != 0:
                acc += 1
            prefix[r, c + 1] = acc
    return prefix


@njit(cache=True, nogil=True)
def _interval_hit(prefix: np.ndarray, r: int, x0: float, x1: float, inv_res: float, cols: int) -> bool:
    c0 = int(math.floor(x0 * inv_res))
    c1 = int(math.floor(x1 * inv_res))
    if c0 < 0 or c1 >= cols:
        return True
    return prefix[r, c1 + 1] - prefix[r, c0] > 0


@njit(cache=True, nogil=True)
def _band_spans_hit(pts: np.ndarray, yline: float, r: int, prefix: np.ndarray, inv_res: float, cols: int) -> bool:
    """Test the polygon's interior spans along the horizontal line y = yline (``pts`` rows: x,
    y, scratch for the crossings; indexed in place so no array views are made)."""
    k = pts.shape[1]
    n = 0
    for i in range(k):
        j = (i + 1) % k
        yi, yj = pts[1, i], pts[1, j]
        if (yi <= yline < yj) or (yj <= yline < yi):
            t = (yline - yi) / (yj - yi)
            pts[2, n] = pts[0, i] + t * (pts[0, j] - pts[0, i])
            n += 1
    # insertion sort of the crossings
    for a in range(1, n):
        key = pts[2, a]
        b = a - 1
        while b >= 0 and pts[2, b] > key:
            pts[2, b + 1] = pts[2, b]
            b -= 1
        pts[2, b + 1] = key
    for a in range(0, n - 1, 2):  # noqa: SIM110 - numba has no any() over generators
        if _interval_hit(prefix, r, pts[2, a], pts[2, a + 1], inv_res, cols):
            return True
    return False


@njit(cache=True, nogil=True)
def polygon_hits_grid(pts: np.ndarray, prefix: np.ndarray, resolution: float) -> bool:
    """True when the polygon (local-frame vertices in rows 0 (x) and 1 (y) of ``pts``, a (3, K)
    array whose row 2 is scratch) overlaps an occupied or out-of-grid cell."""
    rows = prefix.shape[0]
    cols = prefix.shape[1] - 1
    inv_res = 1.0 / resolution
    k = pts.shape[1]
    ymin = math.inf
    ymax = -math.inf
    xmin = math.inf
    xmax = -math.inf
    for i in range(k):
        xmin = min(xmin, pts[0, i])
        xmax = max(xmax, pts[0, i])
        ymin = min(ymin, pts[1, i])
        ymax = max(ymax, pts[1, i])
    r0 = int(math.floor(ymin * inv_res))
    r1 = int(math.floor(ymax * inv_res))
    if r0 < 0 or r1 >= rows or xmin < 0.0 or xmax >= cols * resolution:
        return True
    # convex polygons (the usual footprint) cover one column interval per row: the hull of the
    # edge pieces inside the row band; others also need the interior spans on the band borders
    sign = 0.0
    convex = True
    for i in range(k):
        j = (i + 1) % k
        m = (i + 2) % k
        cross = (pts[0, j] - pts[0, i]) * (pts[1, m] - pts[1, j]) - (pts[1, j] - pts[1, i]) * (pts[0, m] - pts[0, j])
        if cross != 0.0:
            if sign == 0.0:
                sign = cross
            elif cross * sign < 0.0:
                convex = False
                break
    for r in range(r0, r1 + 1):
        yb0 = r * resolution
        yb1 = yb0 + resolution
        row_lo = math.inf
        row_hi = -math.inf
        for i in range(k):
            j = (i + 1) % k
            xa, ya, xb, yb = pts[0, i], pts[1, i], pts[0, j], pts[1, j]
            lo_y = min(ya, yb)
            hi_y = max(ya, yb)
            if hi_y < yb0 or lo_y > yb1:
                continue
            if ya == yb:
                x0, x1 = min(xa, xb), max(xa, xb)
            else:
                t0 = (yb0 - ya) / (yb - ya)
                t1 = (yb1 - ya) / (yb - ya)
                if t0 > t1:
                    t0, t1 = t1, t0
                t0 = max(t0, 0.0)
                t1 = min(t1, 1.0)
                xs0 = xa + t0 * (xb - xa)
                xs1 = xa + t1 * (xb - xa)
                x0, x1 = min(xs0, xs1), max(xs0, xs1)
            if convex:
                row_lo = min(row_lo, x0)
                row_hi = max(row_hi, x1)
            elif _interval_hit(prefix, r, x0, x1, inv_res, cols):
                return True
        if convex:
            if row_lo <= row_hi and _interval_hit(prefix, r, row_lo, row_hi, inv_res, cols):
                return True
            continue
        if _band_spans_hit(pts, yb0, r, prefix, inv_res, cols):
            return True
        if _band_spans_hit(pts, yb1 - 1e-12 * resolution, r, prefix, inv_res, cols):
            return True
    return False


@njit(cache=True, nogil=True)
def pose_collides(
    x: float,
    y: float,
    theta: float,
    polygon: np.ndarray,
    prefix: np.ndarray,
    dist: np.ndarray,
    resolution: float,
    circles: np.ndarray,
    scratch: np.ndarray,
) -> bool:
    """Exact footprint test at a local-frame pose, with distance-transform quick accept/reject.

    ``circles`` (M+1, 3) holds vehicle-frame circles (cx, cy, r): row 0 is inscribed in the
    polygon (an obstacle inside it is a collision), rows 1.. cover the polygon (all of them
    clear means no collision); see :func:`footprint_circles`. ``scratch`` is a (3, K) float
    array for a K-vertex polygon (see :func:`new_scratch`)."""
    rows, cols = dist.shape
    c = math.cos(theta)
    s = math.sin(theta)
    inv_res = 1.0 / resolution
    if covering_circles_clear(x, y, c, s, circles, dist, inv_res, resolution, 0.0, 0.0):
        return False
    if circles[0, 2] > 0.0:
        ix = x + c * circles[0, 0] - s * circles[0, 1]
        iy = y + s * circles[0, 0] + c * circles[0, 1]
        irow = int(math.floor(iy * inv_res))
        icol = int(math.floor(ix * inv_res))
        if 0 <= irow < rows and 0 <= icol < cols and dist[irow, icol] + 0.5 * SQRT2 * resolution < circles[0, 2]:
            return True
    for i in range(polygon.shape[0]):
        scratch[0, i] = x + c * polygon[i, 0] - s * polygon[i, 1]
        scratch[1, i] = y + s * polygon[i, 0] + c * polygon[i, 1]
    return polygon_hits_grid(scratch, prefix, resolution)


class Footprint(NamedTuple):
    """A footprint as the kernels use it (numba passes it as one tuple): the polygon (K, 2), its
    circles (see :func:`footprint_circles`), ``reach`` (largest vertex distance from the reference
    point) and ``spacing``, the most any footprint point may move between two exact tests."""

    polygon: np.ndarray
    circles: np.ndarray
    reach: float
    spacing: float


class GridTables(NamedTuple):
    """The grid as the kernels use it: row prefix sums of occupancy, the obstacle distance
    transform (m) and the cell size (m)."""

    prefix: np.ndarray
    distance: np.ndarray
    resolution: float


@njit(cache=True, nogil=True)
def advance(x: float, y: float, th: float, turn: int, s: float, radius: float):
    """Pose after signed arc length ``s`` with turn -1 (right), 0 (straight), +1 (left) at ``radius``."""
    if turn == 0:
        return x + s * math.cos(th), y + s * math.sin(th), th
    kappa = turn / radius
    dth = kappa * s
    chord = 2.0 * math.sin(0.5 * dth) / kappa
    mid = th + 0.5 * dth
    return x + chord * math.cos(mid), y + chord * math.sin(mid), th + dth


@njit(cache=True, nogil=True)
def motion_free(x: float, y: float, th: float, turn: int, s: float, radius: float, fp: Footprint,
                grid: GridTables, scratch: np.ndarray) -> bool:
    """Continuous test of one arc or straight from local pose (x, y, th) (see :func:`advance`):
    a quick accept of the whole sweep by the covering circles, else exact tests of the polygon
    at sub-steps where no footprint point moves more than ``fp.spacing``. A footprint padded by
    spacing / 2 thus covers the whole sweep of the unpadded one (the padded search footprint)."""
    res = grid.resolution
    circles, polygon, dist, prefix = fp.circles, fp.polygon, grid.distance, grid.prefix
    c = math.cos(th)
    sn = math.sin(th)
    a = abs(s)
    dth = a / radius if turn != 0 else 0.0
    if covering_circles_clear(x, y, c, sn, circles, dist, 1.0 / res, res, a, dth):
        return True
    move = a + fp.reach * dth
    steps = max(1, int(math.ceil(move / fp.spacing)))
    # conservative advancement: where the covering circles clear obstacles by a margin, every
    # later sub-step pose whose circle centres move less than that margin is free too
    centre_reach = 0.0
    for i in range(1, circles.shape[0]):
        centre_reach = max(centre_reach, math.hypot(circles[i, 0], circles[i, 1]))
    step_move = (a + centre_reach * dth) / steps
    k = 1
    while k <= steps:
        px, py, pt = advance(x, y, th, turn, s * k / steps, radius)
        margin = circles_margin(px, py, math.cos(pt), math.sin(pt), circles, dist, res)
        if margin > 0.0:
            k += 1 + (int(margin / step_move) if step_move > 0.0 else steps)
            continue
        if pose_collides(px, py, pt, polygon, prefix, dist, res, circles, scratch):
            return False
        k += 1
    return True


@njit(cache=True, nogil=True)
def circles_margin(x: float, y: float, c: float, s: float, circles: np.ndarray, dist: np.ndarray,
                   resolution: float) -> float:
    """How far (m) every covering circle (rows 1..) at this local pose may move and still keep
    clear of obstacles by the quick-accept rule of :func:`covering_circles_clear`; <= 0 when the
    quick accept fails, -1 when a circle centre is off the grid."""
    rows, cols = dist.shape
    inv_res = 1.0 / resolution
    worst = math.inf
    for i in range(1, circles.shape[0]):
        ox = x + c * circles[i, 0] - s * circles[i, 1]
        oy = y + s * circles[i, 0] + c * circles[i, 1]
        orow = int(math.floor(oy * inv_res))
        ocol = int(math.floor(ox * inv_res))
        if not (0 <= orow < rows and 0 <= ocol < cols):
            return -1.0
        worst = min(worst, dist[orow, ocol] - SQRT2 * resolution - circles[i, 2])
    return worst


@njit(cache=True, nogil=True)
def new_scratch(polygon: np.ndarray) -> np.ndarray:
    """Scratch space for :func:`pose_collides` with this polygon."""
    return np.empty((3, polygon.shape[0]))


@njit(cache=True, nogil=True)
def path_segment_collisions(
    poses: np.ndarray,
    polygon: np.ndarray,
    prefix: np.ndarray,
    dist: np.ndarray,
    resolution: float,
    circles: np.ndarray,
    reach: float,
) -> np.ndarray:
    """Flags per pose i: 1 when pose i, or the motion from pose i-1 to pose i interpolated so no
    footprint point moves more than half a cell between tests, collides. ``reach`` = largest
    distance of a footprint vertex from the reference point."""
    n = poses.shape[0]
    flags = np.zeros(n, dtype=np.uint8)
    if n == 0:
        return flags
    scratch = new_scratch(polygon)
    if pose_collides(poses[0, 0], poses[0, 1], poses[0, 2], polygon, prefix, dist, resolution, circles, scratch):
        flags[0] = 1
    half = 0.5 * resolution
    for i in range(1, n):
        x0, y0, t0 = poses[i - 1, 0], poses[i - 1, 1], poses[i - 1, 2]
        dx = poses[i, 0] - x0
        dy = poses[i, 1] - y0
        dt = wrap_angle_scalar(poses[i, 2] - t0)
        move = math.sqrt(dx * dx + dy * dy) + reach * abs(dt)
        steps = max(1, int(math.ceil(move / half)))
        for k in range(1, steps + 1):
            f = k / steps
            if pose_collides(
                x0 + f * dx, y0 + f * dy, t0 + f * dt, polygon, prefix, dist, resolution, circles, scratch
            ):
                flags[i] = 1
                break
    return flags


@njit(cache=True, nogil=True)
def outline_clearance(
    poses: np.ndarray, polygon: np.ndarray, dist: np.ndarray, resolution: float
) -> float:
    """Smallest distance from the footprint outline (sampled every cell) to an occupied cell
    centre minus half a cell, over all poses; 0 when the outline touches an obstacle."""
    rows, cols = dist.shape
    inv_res = 1.0 / resolution
    best = 1e18
    k = polygon.shape[0]
    for p in range(poses.shape[0]):
        c = math.cos(poses[p, 2])
        s = math.sin(poses[p, 2])
        for i in range(k):
            j = (i + 1) % k
            ax, ay = polygon[i, 0], polygon[i, 1]
            bx, by = polygon[j, 0], polygon[j, 1]
            length = math.hypot(bx - ax, by - ay)
            m = max(1, int(math.ceil(length * inv_res)))
            for q in range(m):
                f = q / m
                vx = ax + f * (bx - ax)
                vy = ay + f * (by - ay)
                wx = poses[p, 0] + c * vx - s * vy
                wy = poses[p, 1] + s * vx + c * vy
                row = int(math.floor(wy * inv_res))
                col = int(math.floor(wx * inv_res))
                if row < 0 or col < 0 or row >= rows or col >= cols:
                    return 0.0
                d = dist[row, col] - 0.5 * resolution
                if d < best:
                    best = d
    return max(best, 0.0)


def footprint_circles(polygon: np.ndarray) -> np.ndarray:
    """Circles for the quick tests, (M+1, 3) rows (cx, cy, r) in the vehicle frame: row 0 an
    inscribed circle (at the vertex mean, radius 0 when that point is outside), rows 1..M circles
    covering the polygon's bounding box cut into M near-square pieces along its long side."""
    lo, hi = polygon.min(axis=0), polygon.max(axis=0)
    size = hi - lo
    long_axis = 0 if size[0] >= size[1] else 1
    pieces = max(1, math.ceil(size[long_axis] / max(size[1 - long_axis], 1e-9) - 1e-9))
    rows = []
    inner = polygon.mean(axis=0)
    r_in = 0.0
    if _point_in_polygon(inner, polygon):
        r_in = min(
            point_segment_distance(inner, polygon[i], polygon[(i + 1) % len(polygon)])
            for i in range(len(polygon))
        )
    rows.append([inner[0], inner[1], r_in])
    piece = size.copy()
    piece[long_axis] = size[long_axis] / pieces
    for k in range(pieces):
        centre = lo + piece / 2.0
        centre[long_axis] = lo[long_axis] + (k + 0.5) * piece[long_axis]
        rows.append([centre[0], centre[1], 0.5 * float(np.hypot(*piece)) + 1e-9])
    return np.array(rows, dtype=np.float64)


def _points_outline_distance(points: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Distance from each point (N, 2) to the polygon's outline."""
    a = poly
    b = np.roll(poly, -1, axis=0)
    ab = b - a
    rel = points[:, None, :] - a[None, :, :]
    t = np.clip((rel * ab[None]).sum(axis=2) / np.maximum((ab * ab).sum(axis=1), 1e-18)[None], 0.0, 1.0)
    closest = a[None] + t[:, :, None] * ab[None]
    return np.hypot(*(points[:, None, :] - closest).transpose(2, 0, 1)).min(axis=1)


def _polygon_square_gap(poly: np.ndarray, x0: float, y0: float, size: float) -> float:
    """Distance between a polygon and the axis-aligned square [x0, x0+size] x [y0, y0+size], 0
    when they overlap (a vertex of one inside the other, or crossing edges)."""
    square = np.array([[x0, y0], [x0 + size, y0], [x0 + size, y0 + size], [x0, y0 + size]])
    if any(_point_in_polygon(v, poly) for v in square) or \
            any(x0 <= v[0] <= x0 + size and y0 <= v[1] <= y0 + size for v in poly):
        return 0.0
    best = math.inf
    for a, b in ((poly, square), (square, poly)):
        for v in a:
            for i in range(len(b)):
                best = min(best, point_segment_distance(v, b[i], b[(i + 1) % len(b)]))
    # disjoint convex-or-not polygons without contained vertices can still cross edge to edge
    return 0.0 if best < 1e-12 or _edges_cross(poly, square) else best


def _edges_cross(a: np.ndarray, b: np.ndarray) -> bool:
    def orient(p, q, r) -> float:
        return (q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0])

    for i in range(len(a)):
        p, q = a[i], a[(i + 1) % len(a)]
        for j in range(len(b)):
            r, t = b[j], b[(j + 1) % len(b)]
            if orient(p, q, r) * orient(p, q, t) < 0 and orient(r, t, p) * orient(r, t, q) < 0:
                return True
    return False


def _point_in_polygon(point: np.ndarray, polygon: np.ndarray) -> bool:
    inside = False
    x, y = point
    n = len(polygon)
    for i in range(n):
        (xa, ya), (xb, yb) = polygon[i], polygon[(i + 1) % n]
        if (ya > y) != (yb > y) and x < xa + (y - ya) * (xb - xa) / (yb - ya):
            inside = not inside
    return inside



@dataclass(frozen=True)
class CollisionChecker:
    """Footprint-vs-grid collision tests for one vehicle on one grid; immutable, thread-safe."""

    grid: GridMap
    vehicle: Vehicle
    distance: np.ndarray = field(init=False, repr=False)
    prefix: np.ndarray = field(init=False, repr=False)
    circles: np.ndarray = field(init=False, repr=False)
    polygon: np.ndarray = field(init=False, repr=False)
    reach: float = field(init=False)

    def __post_init__(self) -> None:
        occupied = np.ascontiguousarray(self.grid.occupied, dtype=np.uint8)
        object.__setattr__(self, "distance", obstacle_distance(occupied, self.grid.resolution))
        object.__setattr__(self, "prefix", _row_prefix(occupied))
        polygon = np.ascontiguousarray(self.vehicle.collision_polygon, dtype=np.float64)
        object.__setattr__(self, "polygon", polygon)
        object.__setattr__(self, "circles", footprint_circles(polygon))
        object.__setattr__(self, "reach", float(np.max(np.hypot(polygon[:, 0], polygon[:, 1]))))

    def tables(self) -> GridTables:
        """The grid tables the kernels take."""
        return GridTables(self.prefix, self.distance, float(self.grid.resolution))

    def footprint(self, spacing: float | None = None) -> Footprint:
        """The exact footprint for the kernels; ``spacing`` defaults to half a cell."""
        step = 0.5 * self.grid.resolution if spacing is None else spacing
        return Footprint(self.polygon, self.circles, float(self.reach), float(step))

    # -- single poses -------------------------------------------------------------------------
    def local_pose_free(self, x: float, y: float, theta: float) -> bool:
        """Exact test of a pose given in the grid's local frame."""
        return not pose_collides(
            x, y, theta, self.polygon, self.prefix, self.distance, self.grid.resolution, self.circles,
            np.empty((3, self.polygon.shape[0])),  # new_scratch's array, without a numba call
        )

    def pose_free(self, x: float, y: float, theta: float) -> bool:
        """Exact test of a world-frame pose: True when the footprint touches no occupied cell."""
        lx, ly, lt = self.grid.world_to_local(x, y, theta)
        return self.local_pose_free(lx, ly, lt)

    def pose_free_on_grid(self, x: float, y: float, theta: float) -> bool:
        """``on_grid(grid, x, y) and pose_free(x, y, theta)`` for finite floats, converting the
        pose to the local frame once."""
        lx, ly, lt = self.grid.world_to_local(x, y, theta)
        return local_on_grid(self.grid, lx, ly) and self.local_pose_free(lx, ly, lt)

    def check_pose(self, field_name: str, pose: tuple[float, float, float]) -> tuple[float, float, float]:
        """Validate a world pose: finite numbers, inside the map, footprint collision-free.

        Returns the pose as floats; raises InputError, OutOfMapError or InCollisionError."""
        if type(pose) is tuple and len(pose) == 3 and all(type(v) is float for v in pose) and math.isfinite(sum(pose)):
            x, y, theta = pose  # three finite Python floats already (what every request pose is by now)
        else:
            try:
                x, y, theta = (float(v) for v in pose)
            except (TypeError, ValueError):
                raise InputError(field_name, pose, "must be three numbers x, y, theta") from None
            for name, value in (("x", x), ("y", y), ("theta", theta)):
                require_finite(f"{field_name}.{name}", value)
        lx, ly, lt = self.grid.world_to_local(x, y, theta)  # once: ``on_grid`` and ``pose_free`` of the pose
        if not local_on_grid(self.grid, lx, ly):
            raise OutOfMapError(
                field_name, (x, y, theta), f"is outside the map ({self._extent_text()})"
            )
        if not self.local_pose_free(lx, ly, lt):
            raise InCollisionError(field_name, (round(x, 3), round(y, 3), round(theta, 3)),
                                   self._collision_text(x, y, theta))
        return x, y, theta

    def footprint_clearance(self, x: float, y: float, theta: float) -> float:
        """Distance (m) from the unpadded vehicle outline at a world pose to the nearest occupied
        (or off-grid) cell square, 0 when one overlaps it; looked up within the padding plus a cell."""
        lx, ly, lt = self.grid.world_to_local(x, y, theta)
        c, s = math.cos(lt), math.sin(lt)
        fp = np.asarray(self.vehicle.footprint, dtype=np.float64)
        poly = np.column_stack((lx + c * fp[:, 0] - s * fp[:, 1], ly + s * fp[:, 0] + c * fp[:, 1]))
        res = self.grid.resolution
        window = self.vehicle.padding + 2.0 * res
        c0, r0 = (int(math.floor(v / res - window / res)) for v in poly.min(axis=0))
        c1, r1 = (int(math.floor(v / res + window / res)) for v in poly.max(axis=0))
        rows, cols = self.grid.occupied.shape
        rr, cc = np.mgrid[r0:r1 + 1, c0:c1 + 1]
        outside = (rr < 0) | (cc < 0) | (rr >= rows) | (cc >= cols)
        hit = outside.copy()
        inside = ~outside
        hit[inside] = self.grid.occupied[rr[inside], cc[inside]] != 0
        if not hit.any():
            return window
        unpadded = np.ascontiguousarray(fp)
        if pose_collides(lx, ly, lt, unpadded, self.prefix, self.distance, res, footprint_circles(unpadded),
                         new_scratch(unpadded)):
            return 0.0
        rows_hit, cols_hit = rr[hit], cc[hit]
        centres = np.column_stack(((cols_hit + 0.5) * res, (rows_hit + 0.5) * res))
        d = _points_outline_distance(centres, poly)
        near = d - 0.5 * SQRT2 * res <= d.min() + 1e-12  # only these squares can be the closest
        return min(_polygon_square_gap(poly, col * res, row * res, res)
                   for row, col in zip(rows_hit[near], cols_hit[near], strict=True))

    def _collision_text(self, x: float, y: float, theta: float) -> str:
        gap = self.footprint_clearance(x, y, theta)
        pad = self.vehicle.padding
        need = f"more than {pad:.3f} m needed (the footprint padding" if pad > 0 else \
            "more than 0 m needed (no footprint padding"
        return (f"vehicle footprint overlaps an obstacle at pose ({x:.3f}, {y:.3f}, {theta:.3f}): clearance "
                f"{gap:.3f} m from the vehicle outline to the nearest occupied cell, {need}; a cell whose "
                f"square touches the padded footprint counts as hit)")

    def _extent_text(self) -> str:
        g = self.grid
        return f"origin ({g.origin_x:g}, {g.origin_y:g}), {g.width_m:g} m x {g.height_m:g} m"

    # -- paths --------------------------------------------------------------------------------
    def path_collisions(self, poses: np.ndarray) -> np.ndarray:
        """Indices i of world-frame poses where pose i, or the motion into it from pose i-1
        (checked at <= half a cell), collides."""
        local = self._local(poses)
        flags = path_segment_collisions(
            local, self.polygon, self.prefix, self.distance, self.grid.resolution, self.circles, self.reach
        )
        return flags.nonzero()[0]  # np.flatnonzero of the 1-D flags, without its wrappers

    def path_free(self, poses: np.ndarray) -> bool:
        """True when the whole world-frame path is collision-free under the continuous check."""
        return len(self.path_collisions(poses)) == 0

    def clearance(self, poses: np.ndarray) -> float:
        """Minimum distance (m, to within a cell) between the unpadded footprint and obstacles."""
        local = self._local(poses)
        outline = np.ascontiguousarray(self.vehicle.footprint, dtype=np.float64)
        return float(outline_clearance(local, outline, self.distance, self.grid.resolution))

    def with_obstacles(self, circles=(), polygons=()) -> CollisionChecker:
        """A checker on this grid plus extra world-frame discs (x, y, r) and polygons."""
        if not circles and not polygons:
            return self
        return CollisionChecker(self.grid.with_obstacles(circles=circles, polygons=polygons), self.vehicle)

    def _local(self, poses: np.ndarray) -> np.ndarray:
        arr = np.asarray(poses, dtype=np.float64)
        if arr.ndim != 2 or arr.shape[1] < 3:
            raise InputError("poses", arr.shape, "must be an (N, >=3) array of x, y, theta")
        return np.ascontiguousarray(self.grid.poses_world_to_local(arr[:, :3]))
