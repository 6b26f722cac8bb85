"""Hybrid A* (Dolgov et al.) for car-like vehicles that drive forward and in reverse.

States are continuous poses kept one per (x, y, heading-bin) cell of a lattice; motion
primitives are a straight and two arcs at the minimum turning radius, forward and (when
allowed) reverse. Costs follow Nav2 Smac's names and meaning, plus a cusp (gear change)
penalty; the reverse and cusp penalties also price the analytic Reeds-Shepp expansions. The
heuristic is the max of the obstacle-free Reeds-Shepp length (within ``lookup_table_size``) and
the obstacle-aware 2D distance field of the goal, which is reusable across requests. Every
primitive and every analytic expansion is collision-checked continuously (no footprint point
moves more than half a cell between exact tests), and the time limit is a deadline checked
inside the search.
"""

from __future__ import annotations

import math
import threading
import time
import warnings
from collections.abc import Iterable
from dataclasses import dataclass, field, replace
from enum import StrEnum

import numpy as np
from numba import njit, objmode
from numba.core.errors import NumbaWarning

from .collision import (
    CollisionChecker,
    footprint_circles,
    new_scratch,
    pose_collides,
)
from .errors import CorridorError, InCollisionError, InputError, OutOfMapError, require_finite
from .geometry import covering_circles_clear, wrap_angle_scalar
from .heap import heap_pop, heap_push
from .heuristic import HeuristicField, distance_field, lattice_traversable
from .path import Path, PathPart
from .reeds_shepp import (
    MAX_CANDIDATES,
    MAX_SEGMENTS,
    SEG_L,
    SEG_R,
    SEG_S,
    rs_candidates,
    rs_distance,
    rs_sample,
    rs_sample_count,
)
from .vehicle import pad_polygon

# The deadline check re-enters the interpreter for a microsecond every 64 expansions; numba
# warns that this section cannot run in parallel, which is intended.
warnings.filterwarnings("ignore", message="Code running in object mode", category=NumbaWarning)

TWO_PI = 2.0 * math.pi
# padding (in cells) of the footprint the search checks primitives with; see _motion_free
COARSE_PAD_CELLS = 2.0
# within this many footprint reaches of the start or goal (in cost / heuristic), a primitive or
# analytic expansion the padded test rejects is retried with exact tests, so tight docking works
FINE_RADIUS_REACH = 3.0
# the 2D heuristic field's cells are this many lattice cells wide (4x fewer cells to fill per goal)
FIELD_CELL_LATTICES = 2


class PlanStatus(StrEnum):
    """Outcome of a search (OMPL-like vocabulary)."""

    OK = "ok"
    NO_PATH = "no_path"
    TIMEOUT = "timeout"
    INVALID_START = "invalid_start"
    INVALID_GOAL = "invalid_goal"


@dataclass(frozen=True)
class SearchParams:
    """Hybrid A* parameters; names follow Nav2 Smac where it has them (see docs/parameters.md)."""

    angle_quantization_bins: int = 72
    reverse_penalty: float = 2.0
    change_penalty: float = 0.3
    non_straight_penalty: float = 1.2
    cusp_penalty: float = 3.0
    analytic_expansion_ratio: float = 3.5
    analytic_expansion_max_length: float = 15.0
    analytic_candidates: int = 4
    max_iterations: int = 1_000_000
    max_planning_time: float = 5.0
    tolerance: float = 0.0
    lattice_resolution: float = 0.1
    lookup_table_size: float = 10.0
    path_spacing: float = 0.05
    allow_reverse: bool = True
    heuristic_weight: float = 2.0
    cost_penalty: float = 2.0
    inflation_radius: float = 0.6

    def validated(self) -> SearchParams:
        """Return self after checking every value, raising InputError naming the field."""
        if int(self.angle_quantization_bins) < 8:
            raise InputError("angle_quantization_bins", self.angle_quantization_bins, "must be >= 8")
        for name in ("reverse_penalty", "non_straight_penalty", "heuristic_weight"):
            if require_finite(name, getattr(self, name)) < 1.0:
                raise InputError(name, getattr(self, name), "must be >= 1")
        for name in ("change_penalty", "cusp_penalty", "tolerance", "analytic_expansion_max_length",
                     "lookup_table_size", "cost_penalty", "inflation_radius"):
            if require_finite(name, getattr(self, name)) < 0.0:
                raise InputError(name, getattr(self, name), "must be >= 0")
        for name in ("analytic_expansion_ratio", "max_planning_time", "lattice_resolution", "path_spacing"):
            if not require_finite(name, getattr(self, name)) > 0.0:
                raise InputError(name, getattr(self, name), "must be > 0")
        if int(self.max_iterations) < 1:
            raise InputError("max_iterations", self.max_iterations, "must be >= 1")
        if int(self.analytic_candidates) < 1:
            raise InputError("analytic_candidates", self.analytic_candidates, "must be >= 1")
        return self


@dataclass
class SearchResult:
    """A search outcome: status, path (world frame) when ok, statistics and a message."""

    status: PlanStatus
    path: Path | None
    expansions: int
    time_s: float
    message: str = ""
    error: CorridorError | None = None
    goal_error: float = 0.0

    @property
    def ok(self) -> bool:
        """True when a path was found."""
        return self.status is PlanStatus.OK


class SearchWorkspace:
    """The big per-search arrays (state -> node index). Not thread-safe: one per thread."""

    def __init__(self) -> None:
        self.state_node = np.full(0, -1, dtype=np.int32)

    def ensure(self, size: int) -> np.ndarray:
        """An all -1 int32 array of ``size`` (the kernel leaves it all -1 after every search)."""
        if self.state_node.shape[0] != size:
            self.state_node = np.full(size, -1, dtype=np.int32)
        return self.state_node


# Kernel parameter vector layout
_P_RADIUS, _P_PRIM_LEN, _P_PRIM_DTH, _P_REV, _P_CHANGE, _P_NONSTRAIGHT, _P_CUSP = 0, 1, 2, 3, 4, 5, 6
_P_ANA_RATIO, _P_ANA_MAX, _P_MAX_ITER, _P_DEADLINE, _P_GOAL_POS_TOL, _P_GOAL_HEAD_TOL = 7, 8, 9, 10, 11, 12
_P_LOOKUP, _P_REVERSE_OK, _P_LATTICE, _P_BINS, _P_ANA_K, _P_TOL, _P_INX, _P_INY = 13, 14, 15, 16, 17, 18, 19, 20
_P_NX, _P_NY, _P_HWEIGHT, _P_COST_PEN, _P_INFL, _P_FINE_RADIUS, _P_FIELD_CELL = 21, 22, 23, 24, 25, 26, 27
_N_PARAMS = 28

# Kernel status codes
_S_ANALYTIC, _S_REGION, _S_EXHAUSTED, _S_TIMEOUT, _S_ITERATIONS, _S_APPROX = 0, 1, 2, 3, 4, 5


# The parameter arrays of the searches running now, by thread, and deadlines imposed on threads
# from outside (``cut_searches``): a shutting-down service stops its workers' kernels with them.
_searches_lock = threading.Lock()
_searches: dict[int, np.ndarray] = {}
_cutoffs: dict[int, float] = {}


def cut_searches(thread_ids: Iterable[int], at: float) -> int:
    """Make every Hybrid A* search on the threads ``thread_ids`` (running now or started later)
    end by ``at`` (a ``time.perf_counter()`` value) with a timeout. Returns how many running
    searches were cut. ``release_cut`` lifts it for a thread."""
    cut = 0
    with _searches_lock:
        for ident in thread_ids:
            _cutoffs[ident] = min(at, _cutoffs.get(ident, math.inf))
            P = _searches.get(ident)
            if P is not None and P[_P_DEADLINE] > at:
                P[_P_DEADLINE] = at
                cut += 1
    return cut


def release_cut(thread_id: int) -> None:
    """Forget the cut of ``thread_id`` (call when that thread ends: thread ids are reused)."""
    with _searches_lock:
        _cutoffs.pop(thread_id, None)


@njit(cache=True, nogil=True)
def _now() -> float:
    with objmode(t="float64"):
        t = time.perf_counter()
    return t


@njit(cache=True, nogil=True)
def _advance(x: float, y: float, th: float, turn: int, s: float, radius: float):
    """Pose after signed arc length ``s`` with turn -1 (right), 0 (straight), +1 (left)."""
    if turn == 0:
        return x + s * math.cos(th), y + s * math.sin(th), th
    kappa = turn / radius
    dth = kappa * s
    chord = 2.0 * math.sin(0.5 * dth) / kappa
    mid = th + 0.5 * dth
    return x + chord * math.cos(mid), y + chord * math.sin(mid), th + dth


@njit(cache=True, nogil=True)
def _motion_free(x, y, th, turn, s, radius, polygon, circles, prefix, dist, res, scratch, reach, spacing) -> bool:
    """Continuous check of one primitive: a quick accept of the whole sweep by the covering
    circles, else exact tests of ``polygon`` at sub-steps where no footprint point moves more than
    ``spacing``. The search passes its footprint padded by spacing / 2, which makes the sub-step
    tests cover the whole sweep of the unpadded footprint."""
    c = math.cos(th)
    sn = math.sin(th)
    a = abs(s)
    dth = a / radius if turn != 0 else 0.0
    if covering_circles_clear(x, y, c, sn, circles, dist, 1.0 / res, res, a, dth):
        return True
    move = a + reach * dth
    steps = max(1, int(math.ceil(move / spacing)))
    for k in range(1, steps + 1):
        px, py, pt = _advance(x, y, th, turn, s * k / steps, radius)
        if pose_collides(px, py, pt, polygon, prefix, dist, res, circles, scratch):
            return False
    return True


@njit(cache=True, nogil=True)
def _h_cost(x, y, th, gx, gy, gt, field, P) -> float:
    """max(obstacle-aware 2D field at the inscribed-circle centre, Reeds-Shepp length)."""
    cell = P[_P_FIELD_CELL]
    ny, nx = field.shape
    cx = x + math.cos(th) * P[_P_INX] - math.sin(th) * P[_P_INY]
    cy = y + math.sin(th) * P[_P_INX] + math.cos(th) * P[_P_INY]
    ix = int(cx / cell)
    iy = int(cy / cell)
    if ix < 0 or iy < 0 or ix >= nx or iy >= ny:
        return math.inf
    h2 = field[iy, ix]
    if h2 == math.inf:
        return math.inf
    d = math.hypot(gx - x, gy - y)
    if d < P[_P_LOOKUP]:
        hrs = rs_distance(x, y, th, gx, gy, gt, P[_P_RADIUS])
        return P[_P_HWEIGHT] * max(h2, hrs)
    return P[_P_HWEIGHT] * max(h2, d)


@njit(cache=True, nogil=True)
def _proximity(x, y, th, circles, dist, res, inflation) -> float:
    """0 (far from obstacles) .. 1 (touching): how much of ``inflation`` metres of clearance the
    footprint's covering circles lack at this pose."""
    if inflation <= 0.0:
        return 0.0
    rows, cols = dist.shape
    c = math.cos(th)
    s = math.sin(th)
    worst = 0.0
    for i in range(1, circles.shape[0]):
        ox = x + c * circles[i, 0] - s * circles[i, 1]
        oy = y + s * circles[i, 0] + c * circles[i, 1]
        r = int(oy / res)
        k = int(ox / res)
        if r < 0 or k < 0 or r >= rows or k >= cols:
            return 1.0
        gap = dist[r, k] - circles[0, 2]
        lack = 1.0 - gap / inflation
        if lack > worst:
            worst = lack
    return min(worst, 1.0)


@njit(cache=True, nogil=True)
def _rs_cost(lengths, nseg, arrive_dir, P) -> float:
    """Penalised cost of a Reeds-Shepp path entered with gear ``arrive_dir`` (0 = none)."""
    cost = 0.0
    prev = arrive_dir
    for k in range(nseg):
        seg = abs(lengths[k])
        if seg == 0.0:
            continue
        g = 1 if lengths[k] > 0.0 else -1
        w = seg
        cost += w
        if g < 0:
            cost += w * (P[_P_REV] - 1.0)
        if prev != 0 and g != prev:
            cost += P[_P_CUSP]
        prev = g
    return cost


@njit(cache=True, nogil=True)
def _rs_turn_weighting(types, lengths, nseg, P) -> float:
    extra = 0.0
    for k in range(nseg):
        if types[k] != SEG_S:
            w = abs(lengths[k])
            if lengths[k] < 0.0:
                w *= P[_P_REV]
            extra += w * (P[_P_NONSTRAIGHT] - 1.0)
    return extra


@njit(cache=True, nogil=True)
def _try_analytic(x, y, th, arrive_dir, gx, gy, gt, P, polygon, circles, prefix, dist, res, scratch, reach,
                  spacing, out_types, out_lengths):
    """The cheapest collision-free Reeds-Shepp completion among the ``analytic_candidates``
    cheapest words (each segment checked like a primitive); returns (nseg, cost), nseg 0 if none."""
    types = np.empty((MAX_CANDIDATES, MAX_SEGMENTS), dtype=np.int64)
    lengths = np.empty((MAX_CANDIDATES, MAX_SEGMENTS), dtype=np.float64)
    nsegs = np.empty(MAX_CANDIDATES, dtype=np.int64)
    count = rs_candidates(x, y, th, gx, gy, gt, P[_P_RADIUS], types, lengths, nsegs)
    costs = np.empty(count)
    for i in range(count):
        total = 0.0
        reverse = False
        for k in range(nsegs[i]):
            total += abs(lengths[i, k])
            if lengths[i, k] < 0.0:
                reverse = True
        if total > P[_P_ANA_MAX] or (reverse and P[_P_REVERSE_OK] == 0.0):
            costs[i] = math.inf
        else:
            costs[i] = _rs_cost(lengths[i], nsegs[i], arrive_dir, P) + _rs_turn_weighting(
                types[i], lengths[i], nsegs[i], P)
    order = np.argsort(costs)
    tries = min(count, int(P[_P_ANA_K]))
    radius = P[_P_RADIUS]
    for t in range(tries):
        i = order[t]
        if costs[i] == math.inf:
            break
        px, py, pt = x, y, th
        free = True
        for k in range(nsegs[i]):
            seg_len = lengths[i, k]
            turn = 0 if types[i, k] == SEG_S else (1 if types[i, k] == SEG_L else -1)
            if not _motion_free(px, py, pt, turn, seg_len, radius, polygon, circles, prefix, dist, res,
                                scratch, reach, spacing):
                free = False
                break
            px, py, pt = _advance(px, py, pt, turn, seg_len, radius)
        if free:
            for k in range(MAX_SEGMENTS):
                out_types[k] = types[i, k]
                out_lengths[k] = lengths[i, k]
            return nsegs[i], costs[i]
    return 0, math.inf


@njit(cache=True, nogil=True)
def _grow(a: np.ndarray) -> np.ndarray:
    b = np.empty(a.shape[0] * 2, dtype=a.dtype)
    b[: a.shape[0]] = a
    return b


@njit(cache=True, nogil=True)
def search_kernel(start, goal, P, field, polygon, prefix, dist, res, circles, reach, coarse_polygon,
                  coarse_circles, coarse_reach, coarse_spacing, state_node):
    """The Hybrid A* search in the grid's local frame. Returns (status, goal_node, expansions,
    node_pose (n, 3), node_parent, node_prim, n_nodes, rs_types, rs_lengths, rs_nseg)."""
    bins = int(P[_P_BINS])
    nx = int(P[_P_NX])
    lattice = P[_P_LATTICE]
    binw = TWO_PI / bins
    radius = P[_P_RADIUS]
    prim_len = P[_P_PRIM_LEN]
    n_prims = 6 if P[_P_REVERSE_OK] != 0.0 else 3
    max_iter = int(P[_P_MAX_ITER])
    gx, gy, gt = goal[0], goal[1], goal[2]
    region = P[_P_GOAL_POS_TOL] > 0.0
    rs_types = np.zeros(MAX_SEGMENTS, dtype=np.int64)
    rs_lengths = np.zeros(MAX_SEGMENTS)
    scratch = new_scratch(polygon)

    cap = 4096
    node_pose = np.empty((cap, 3))
    node_g = np.empty(cap)
    node_parent = np.empty(cap, dtype=np.int32)
    node_prim = np.empty(cap, dtype=np.int8)
    node_state = np.empty(cap, dtype=np.int64)
    node_closed = np.zeros(cap, dtype=np.uint8)
    node_fine = np.zeros(cap, dtype=np.uint8)  # 1: pose verified only unpadded
    heap_keys = np.empty(4096)
    heap_items = np.empty(4096, dtype=np.int64)
    heap_size = 0

    sx, sy, st = start[0], start[1], wrap_angle_scalar(start[2])
    n_nodes = 1
    node_pose[0, 0] = sx
    node_pose[0, 1] = sy
    node_pose[0, 2] = st
    node_g[0] = 0.0
    node_parent[0] = -1
    node_prim[0] = -1
    node_fine[0] = 1 if pose_collides(sx, sy, st, coarse_polygon, prefix, dist, res, coarse_circles, scratch) else 0
    node_state[0] = (int(sy / lattice) * nx + int(sx / lattice)) * bins + int(round(st / binw)) % bins
    state_node[node_state[0]] = 0
    h0 = _h_cost(sx, sy, st, gx, gy, gt, field, P)
    heap_keys, heap_items, heap_size = heap_push(heap_keys, heap_items, heap_size, h0, 0)

    status = _S_EXHAUSTED
    goal_node = -1
    expansions = 0
    analytic_countdown = 0
    best_node = 0
    best_dist = math.hypot(gx - sx, gy - sy)

    while heap_size > 0:
        f, cur, heap_size = heap_pop(heap_keys, heap_items, heap_size)
        if node_closed[cur] != 0:
            continue
        node_closed[cur] = 1
        expansions += 1
        if expansions > max_iter:
            status = _S_ITERATIONS
            break
        if (expansions & 63) == 0 and _now() > P[_P_DEADLINE]:  # re-read: cut_searches may lower it
            status = _S_TIMEOUT
            break
        x, y, th = node_pose[cur, 0], node_pose[cur, 1], node_pose[cur, 2]
        g = node_g[cur]
        prim = node_prim[cur]
        arrive_dir = 0 if prim < 0 else (1 if prim < 3 else -1)
        arrive_turn = 0 if prim < 0 else (prim % 3) - 1

        # analytic expansion, attempted more often as the goal gets closer (Nav2's ratio rule)
        h = f - g
        if analytic_countdown <= 0 or h < 2.0 * lattice:
            nseg = 0
            if node_fine[cur] == 0:
                nseg, _cost = _try_analytic(x, y, th, arrive_dir, gx, gy, gt, P, coarse_polygon,
                                              coarse_circles, prefix, dist, res, scratch, coarse_reach,
                                              coarse_spacing, rs_types, rs_lengths)
            if nseg == 0 and (node_fine[cur] != 0 or h < P[_P_FINE_RADIUS]):
                nseg, _cost = _try_analytic(x, y, th, arrive_dir, gx, gy, gt, P, polygon, circles, prefix,
                                              dist, res, scratch, reach, 0.5 * res, rs_types, rs_lengths)
            if nseg > 0:
                status = _S_ANALYTIC
                goal_node = cur
                break
            analytic_countdown = max(int(math.ceil(P[_P_ANA_RATIO])),
                                     int(h / lattice / P[_P_ANA_RATIO]))
        analytic_countdown -= 1

        for p in range(n_prims):
            turn = (p % 3) - 1
            gear = 1 if p < 3 else -1
            s = gear * (prim_len if turn == 0 else P[_P_PRIM_DTH] * radius)
            nxp, nyp, ntp = _advance(x, y, th, turn, s, radius)
            ntp = wrap_angle_scalar(ntp)
            ixp = int(nxp / lattice)
            iyp = int(nyp / lattice)
            if nxp < 0.0 or nyp < 0.0 or ixp >= nx or iyp >= int(P[_P_NY]):
                continue
            sid = (iyp * nx + ixp) * bins + (int(round(ntp / binw)) % bins)
            existing = state_node[sid]
            if existing >= 0 and node_closed[existing] != 0:
                continue
            step_cost = abs(s)
            if turn != 0:
                if arrive_turn == turn:
                    step_cost *= P[_P_NONSTRAIGHT]
                else:
                    step_cost *= P[_P_NONSTRAIGHT] + P[_P_CHANGE]
            if gear < 0:
                step_cost *= P[_P_REV]
            if P[_P_COST_PEN] > 0.0:
                step_cost *= 1.0 + P[_P_COST_PEN] * _proximity(nxp, nyp, ntp, circles, dist, res, P[_P_INFL])
            if arrive_dir != 0 and gear != arrive_dir:
                step_cost += P[_P_CUSP]
            ng = g + step_cost
            if existing >= 0 and ng >= node_g[existing]:
                continue
            hn = _h_cost(nxp, nyp, ntp, gx, gy, gt, field, P)
            if hn == math.inf:
                continue
            # padded sparse tests are valid only from a pose that is free when padded; from other
            # poses (the start, tight spots near start and goal) exact tests every half cell
            child_fine = 0
            if node_fine[cur] == 0:
                free = _motion_free(x, y, th, turn, s, radius, coarse_polygon, coarse_circles, prefix, dist,
                                    res, scratch, coarse_reach, coarse_spacing)
            else:
                free = False
            if not free and (node_fine[cur] != 0 or hn < P[_P_FINE_RADIUS] or g < P[_P_FINE_RADIUS]):
                free = _motion_free(x, y, th, turn, s, radius, polygon, circles, prefix, dist, res, scratch,
                                    reach, 0.5 * res)
                if free and pose_collides(nxp, nyp, ntp, coarse_polygon, prefix, dist, res, coarse_circles,
                                          scratch):
                    child_fine = 1
            if not free:
                continue
            if existing >= 0:
                idx = existing
            else:
                if n_nodes == node_g.shape[0]:
                    new_pose = np.empty((2 * n_nodes, 3))
                    new_pose[:n_nodes] = node_pose
                    node_pose = new_pose
                    node_g = _grow(node_g)
                    node_parent = _grow(node_parent)
                    node_prim = _grow(node_prim)
                    node_state = _grow(node_state)
                    closed = np.zeros(2 * n_nodes, dtype=np.uint8)
                    closed[:n_nodes] = node_closed
                    node_closed = closed
                    node_fine = _grow(node_fine)
                idx = n_nodes
                n_nodes += 1
                node_state[idx] = sid
                state_node[sid] = idx
            node_pose[idx, 0] = nxp
            node_pose[idx, 1] = nyp
            node_pose[idx, 2] = ntp
            node_g[idx] = ng
            node_parent[idx] = cur
            node_prim[idx] = p
            node_fine[idx] = child_fine
            d_goal = math.hypot(gx - nxp, gy - nyp)
            if d_goal < best_dist:
                best_dist = d_goal
                best_node = idx
            if region and d_goal <= P[_P_GOAL_POS_TOL] and abs(wrap_angle_scalar(ntp - gt)) <= P[_P_GOAL_HEAD_TOL]:
                status = _S_REGION
                goal_node = idx
                break
            heap_keys, heap_items, heap_size = heap_push(heap_keys, heap_items, heap_size, ng + hn, idx)
        if status == _S_REGION:
            break

    if goal_node < 0 and P[_P_TOL] > 0.0 and best_dist <= P[_P_TOL]:
        status = _S_APPROX
        goal_node = best_node
    for i in range(n_nodes):
        state_node[node_state[i]] = -1
    return (status, goal_node, expansions, node_pose[:n_nodes].copy(), node_parent[:n_nodes].copy(),
            node_prim[:n_nodes].copy(), n_nodes, rs_types, rs_lengths)


@njit(cache=True, nogil=True)
def _append_samples(out: np.ndarray, rows: int, samples: np.ndarray, m: int) -> int:
    """Append samples[1:m] after row ``rows - 1`` (which equals samples[0] and takes its gear)."""
    out[rows - 1, 3] = samples[0, 3]
    for q in range(1, m):
        out[rows, :] = samples[q, :]
        rows += 1
    return rows


@njit(cache=True, nogil=True)
def trace_path(goal_node, node_pose, node_parent, node_prim, prim_len, prim_dth, radius,
               rs_types, rs_lengths, rs_nseg, spacing):
    """Sample the primitives from the start to ``goal_node`` and the analytic tail at
    ``spacing``; rows (x, y, theta, direction) in the local frame."""
    chain = np.empty(node_pose.shape[0], dtype=np.int64)
    n = 0
    cur = goal_node
    while cur >= 0:
        chain[n] = cur
        n += 1
        cur = node_parent[cur]
    total = 0.0
    for k in range(rs_nseg):
        total += abs(rs_lengths[k])
    cap = 2 + int((n * max(prim_len, prim_dth * radius) + total) / spacing) + 4 * n + 2 * rs_nseg
    out = np.empty((cap, 4))
    start = chain[n - 1]
    out[0, 0] = node_pose[start, 0]
    out[0, 1] = node_pose[start, 1]
    out[0, 2] = node_pose[start, 2]
    out[0, 3] = 1.0
    rows = 1
    types = np.zeros(MAX_SEGMENTS, dtype=np.int64)
    lengths = np.zeros(MAX_SEGMENTS)
    piece = np.empty((int(max(prim_len, prim_dth * radius) / spacing) + 3, 4))
    for j in range(n - 2, -1, -1):
        node = chain[j]
        parent = chain[j + 1]
        p = node_prim[node]
        turn = (p % 3) - 1
        gear = 1 if p < 3 else -1
        types[0] = SEG_S if turn == 0 else (SEG_L if turn > 0 else SEG_R)
        lengths[0] = gear * (prim_len if turn == 0 else prim_dth * radius)
        m = rs_sample(node_pose[parent, 0], node_pose[parent, 1], node_pose[parent, 2], types, lengths, 1,
                      radius, spacing, piece)
        rows = _append_samples(out, rows, piece, m)
        # snap to the stored node pose (identical up to rounding)
        out[rows - 1, 0] = node_pose[node, 0]
        out[rows - 1, 1] = node_pose[node, 1]
        out[rows - 1, 2] = node_pose[node, 2]
    if rs_nseg > 0:
        g = node_pose[goal_node]
        m = rs_sample_count(rs_lengths, rs_nseg, spacing)
        tail = np.empty((m, 4))
        m = rs_sample(g[0], g[1], g[2], rs_types, rs_lengths, rs_nseg, radius, spacing, tail)
        if m > 1:
            if rows + m > out.shape[0]:
                bigger = np.empty((rows + m, 4))
                bigger[:rows] = out[:rows]
                out = bigger
            rows = _append_samples(out, rows, tail, m)
    if rows >= 2:
        out[rows - 1, 3] = out[rows - 2, 3]
    return out[:rows].copy()


@dataclass
class _Lattice:
    size: float
    nx: int
    ny: int
    bins: int
    prim_dth: float
    prim_len: float
    field_size: float
    traversable: np.ndarray = field(repr=False)


class HybridAStar:
    """Hybrid A* planner for one collision checker (grid + vehicle). Cheap to build; keeps the
    lattice and traversability tables; thread-safe when each thread passes its own workspace."""

    def __init__(self, checker: CollisionChecker, params: SearchParams | None = None) -> None:
        params = (params or SearchParams()).validated()
        if not checker.vehicle.allow_reverse and params.allow_reverse:
            params = replace(params, allow_reverse=False)
        self.checker = checker
        self.params = params
        self.lattice = self._build_lattice()
        self._own_workspace = SearchWorkspace()
        # the footprint used for primitives, padded so sparse sub-step tests cover the sweep
        self._coarse_pad = COARSE_PAD_CELLS * checker.grid.resolution
        self._coarse_polygon = np.ascontiguousarray(pad_polygon(checker.polygon, self._coarse_pad))
        self._coarse_circles = footprint_circles(self._coarse_polygon)
        self._coarse_reach = float(np.max(np.hypot(self._coarse_polygon[:, 0], self._coarse_polygon[:, 1])))

    def _build_lattice(self) -> _Lattice:
        grid = self.checker.grid
        res = grid.resolution
        factor = max(1, round(self.params.lattice_resolution / res))
        size = factor * res
        nx = int(math.ceil(grid.cols / factor))
        ny = int(math.ceil(grid.rows / factor))
        bins = int(self.params.angle_quantization_bins)
        binw = TWO_PI / bins
        radius = self.checker.vehicle.min_turning_radius
        # primitive a whole number of bins long, at least one lattice cell (Nav2 asks sqrt(2) cells,
        # which at 72 bins doubles the turn per primitive to 10 degrees and makes zig-zag paths)
        k = max(1, math.ceil(1.0 * size / (radius * binw) - 1e-9))
        prim_dth = k * binw
        # the straight keeps its heading bin, so it must leave the cell even diagonally
        prim_len = max(prim_dth * radius, math.sqrt(2.0) * size + 1e-9)
        circles = self.checker.circles
        threshold = circles[0, 2] - math.sqrt(2.0) * res - 1e-9
        field_size = FIELD_CELL_LATTICES * size
        traversable = lattice_traversable(
            self.checker.distance, res, field_size, math.ceil(nx / FIELD_CELL_LATTICES),
            math.ceil(ny / FIELD_CELL_LATTICES), threshold,
        )
        return _Lattice(size, nx, ny, bins, prim_dth, prim_len, field_size, traversable)

    # -- heuristics ---------------------------------------------------------------------------
    def heuristic_field(self, goal: tuple[float, float, float]) -> HeuristicField:
        """The obstacle-aware 2D distance field towards a world-frame goal pose."""
        gx, gy, gt = self.checker.grid.world_to_local(*(float(v) for v in goal))
        cx, cy = self._inscribed_centre(gx, gy, gt)
        lat = self.lattice
        cell = lat.field_size
        values = distance_field(lat.traversable, int(cx / cell), int(cy / cell), cell)
        return HeuristicField((float(goal[0]), float(goal[1]), float(goal[2])), cell, values)

    def _inscribed_centre(self, x: float, y: float, th: float) -> tuple[float, float]:
        circles = self.checker.circles
        c, s = math.cos(th), math.sin(th)
        return x + c * circles[0, 0] - s * circles[0, 1], y + s * circles[0, 0] + c * circles[0, 1]

    # -- search -------------------------------------------------------------------------------
    def plan(
        self,
        start: tuple[float, float, float],
        goal: tuple[float, float, float],
        *,
        goal_heading_tolerance: float = 0.0,
        goal_position_tolerance: float = 0.0,
        deadline: float | None = None,
        heuristic: HeuristicField | None = None,
        workspace: SearchWorkspace | None = None,
    ) -> SearchResult:
        """Plan from ``start`` to ``goal`` (world poses). With a heading (and position) tolerance
        the goal is a region: any pose within it ends the search. ``deadline`` is an absolute
        ``time.perf_counter()`` value; the earlier of it and ``max_planning_time`` applies."""
        t0 = time.perf_counter()
        params = self.params
        start = tuple(require_finite(f"start.{n}", v) for n, v in zip("xyt", _triple("start", start), strict=True))
        goal = tuple(require_finite(f"goal.{n}", v) for n, v in zip("xyt", _triple("goal", goal), strict=True))
        checks = (("start", start, PlanStatus.INVALID_START), ("goal", goal, PlanStatus.INVALID_GOAL))
        for label, pose, status in checks:
            try:
                self.checker.check_pose(label, pose)
            except (OutOfMapError, InCollisionError) as exc:
                return SearchResult(status, None, 0, time.perf_counter() - t0, str(exc), exc)
        grid = self.checker.grid
        ls = np.array(grid.world_to_local(*start))
        lg = np.array(grid.world_to_local(*goal))
        if heuristic is None or heuristic.goal != goal or heuristic.lattice != self.lattice.field_size:
            heuristic = self.heuristic_field(goal)
        lat = self.lattice
        limit = t0 + params.max_planning_time
        deadline = limit if deadline is None else min(deadline, limit)
        ident = threading.get_ident()
        P = np.zeros(_N_PARAMS)
        P[_P_RADIUS] = self.checker.vehicle.min_turning_radius
        P[_P_PRIM_LEN] = lat.prim_len
        P[_P_PRIM_DTH] = lat.prim_dth
        P[_P_REV] = params.reverse_penalty
        P[_P_CHANGE] = params.change_penalty
        P[_P_NONSTRAIGHT] = params.non_straight_penalty
        P[_P_CUSP] = params.cusp_penalty
        P[_P_ANA_RATIO] = params.analytic_expansion_ratio
        P[_P_ANA_MAX] = params.analytic_expansion_max_length
        P[_P_MAX_ITER] = params.max_iterations
        P[_P_DEADLINE] = deadline
        P[_P_GOAL_POS_TOL] = goal_position_tolerance  # > 0 makes the goal a region
        P[_P_GOAL_HEAD_TOL] = goal_heading_tolerance
        P[_P_LOOKUP] = params.lookup_table_size
        P[_P_REVERSE_OK] = 1.0 if params.allow_reverse else 0.0
        P[_P_LATTICE] = lat.size
        P[_P_FIELD_CELL] = lat.field_size
        P[_P_BINS] = lat.bins
        P[_P_ANA_K] = params.analytic_candidates
        P[_P_TOL] = params.tolerance
        P[_P_INX] = self.checker.circles[0, 0]
        P[_P_INY] = self.checker.circles[0, 1]
        P[_P_NX] = lat.nx
        P[_P_NY] = lat.ny
        P[_P_HWEIGHT] = params.heuristic_weight
        P[_P_COST_PEN] = params.cost_penalty
        P[_P_INFL] = params.inflation_radius
        P[_P_FINE_RADIUS] = FINE_RADIUS_REACH * self.checker.reach
        ws = workspace or self._own_workspace
        state_node = ws.ensure(lat.nx * lat.ny * lat.bins)
        if heuristic.at(*self._inscribed_centre(*ls)) == math.inf:
            return SearchResult(PlanStatus.NO_PATH, None, 0, time.perf_counter() - t0,
                                "goal unreachable: no free corridor wide enough for the vehicle connects "
                                "start and goal")
        ck = self.checker
        with _searches_lock:
            _searches[ident] = P
            P[_P_DEADLINE] = min(P[_P_DEADLINE], _cutoffs.get(ident, math.inf))
        try:
            status, goal_node, expansions, node_pose, node_parent, node_prim, _n, rs_types, rs_lengths = (
                search_kernel(
                    ls, lg, P, heuristic.values, ck.polygon, ck.prefix, ck.distance, grid.resolution, ck.circles,
                    ck.reach, self._coarse_polygon, self._coarse_circles, self._coarse_reach,
                    2.0 * self._coarse_pad, state_node))
        finally:
            with _searches_lock:
                _searches.pop(ident, None)
        elapsed = time.perf_counter() - t0
        if goal_node < 0:
            message = {
                _S_EXHAUSTED: "search exhausted: goal unreachable",
                _S_TIMEOUT: f"time limit reached after {expansions} expansions",
                _S_ITERATIONS: f"iteration limit {params.max_iterations} reached",
            }[status]
            final = PlanStatus.TIMEOUT if status == _S_TIMEOUT else PlanStatus.NO_PATH
            return SearchResult(final, None, expansions, elapsed, message)
        rs_nseg = _nseg_of(rs_lengths) if status == _S_ANALYTIC else 0
        local = trace_path(goal_node, node_pose, node_parent, node_prim, lat.prim_len, lat.prim_dth,
                           P[_P_RADIUS], rs_types, rs_lengths, rs_nseg, params.path_spacing)
        if status == _S_ANALYTIC:
            local[-1, :3] = lg  # exact goal (sampling already ends there up to rounding)
        poses = grid.poses_local_to_world(local)
        path = Path(poses, [PathPart("hybrid_astar", 0, len(poses))])
        goal_error = math.hypot(poses[-1, 0] - goal[0], poses[-1, 1] - goal[1])
        message = f"approximate: ended {goal_error:.3f} m from the goal" if status == _S_APPROX else ""
        return SearchResult(PlanStatus.OK, path, expansions, time.perf_counter() - t0, message,
                            goal_error=goal_error)


def _nseg_of(lengths: np.ndarray) -> int:
    n = 0
    for k, value in enumerate(lengths):
        if value != 0.0:
            n = k + 1
    return n


def _triple(field_name: str, pose) -> tuple:
    try:
        values = tuple(pose)
    except TypeError:
        raise InputError(field_name, pose, "must be a pose (x, y, theta)") from None
    if len(values) != 3:
        raise InputError(field_name, pose, "must have exactly three numbers x, y, theta")
    return values
