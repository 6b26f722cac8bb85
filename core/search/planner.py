"""The Python facade of the search: ``HybridAStar`` builds the lattice once per collision
checker, validates a request, runs the kernel and turns its arrays into a world-frame Path."""

from __future__ import annotations

import contextlib
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from ..collision import CollisionChecker, Footprint, footprint_circles
from ..errors import InCollisionError, OutOfMapError
from ..field_search import field_value, new_state
from ..geometry import TWO_PI
from ..heuristic import HeuristicField, lattice_weights
from ..part_geometry import search_motions
from ..path import Path, PathPart
from ..vehicle import pad_polygon
from .cutoff import cutoff_cell
from .inputs import pose_floats as _pose_floats
from .inputs import pose_triple as _triple  # noqa: F401 - the names tests import from here
from .kernel import search_kernel
from .kernel_gate import still_compiling, wait_open
from .params import (
    S_ANALYTIC,
    S_APPROX,
    S_EXHAUSTED,
    S_ITERATIONS,
    S_STALLED,
    S_TIMEOUT,
    KernelParams,
    PlanStatus,
    SearchParams,
    SearchResult,
)
from .runs import (
    STALLED,
    SearchRun,
    kernel_run,
    reversed_motions,
    reversed_poses,
    reversible,
    run_trace,
    stop_reason,
    unreachable,
)
from .trace import finish_leg

# padding (in cells) of the footprint the search checks primitives with (see kernel)
COARSE_PAD_CELLS = 2.0
# re-plans after the validator's samples fail: exact tests every FINE_SPACING_CELLS, then padded (SWEEP_PAD_CELLS)
FINE_SPACING_CELLS = 0.125
SWEEP_PAD_CELLS = 0.25
# within this many reaches of start or goal, an expansion the padded test rejects is retried exactly (docking)
FINE_RADIUS_REACH = 3.0
# the 2D heuristic field's cells are this many lattice cells wide (4x fewer cells to fill per goal)
FIELD_CELL_LATTICES = 2
#: The share of ``stall_expansions`` a bounded search's reversed fallback (``exhaustive=False``) gets.
BOUNDED_REVERSED_SHARE = 8


_COMPILED: set = set()  # kernels seen compiled in this process (numba never drops an overload)


def compiled(kernel) -> bool:
    """``bool(kernel.signatures)``, asked of numba once per kernel and process after it holds one
    (``Dispatcher.signatures`` builds its list anew: ~9 us, on every search)."""
    if kernel in _COMPILED:
        return True
    if kernel.signatures:
        _COMPILED.add(kernel)
        return True
    return False


def field_kernel_loaded() -> bool:
    """True once ``field_value`` (the kernel ``HeuristicField.at`` calls from Python) holds a
    signature in this process. Not ``expand``: only njit code calls it, so its dispatcher never
    registers one when the kernels load from the numba cache."""
    return compiled(field_value)


class SearchWorkspace:
    """The big per-search arrays (state -> node index). Not thread-safe: one per thread."""

    def __init__(self) -> None:
        self.state_node = np.zeros(0, dtype=np.int32)

    def ensure(self, size: int) -> np.ndarray:
        """An all 0 int32 array of ``size`` (the kernel leaves it all 0 after every search; calloc'd:
        a thread's first search touches only the pages of the states it reaches, not the lattice)."""
        if self.state_node.shape[0] != size:
            self.state_node = np.zeros(size, dtype=np.int32)
        return self.state_node


@dataclass
class _Lattice:
    size: float
    nx: int
    ny: int
    bins: int
    prim_dth: float
    prim_len: float
    field_size: float
    weights: np.ndarray = field(repr=False)  # field cell weights, 0 = not traversable
    top_weight: int = 0  # weights.max(), once (a new goal's field sizes its bucket ring by it)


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
        self._kp_memo: dict[tuple[float, float], tuple] = {}  # (tolerances) -> (params, fields before / after deadline)
        self._tables = checker.tables()
        self._inscribed = float(checker.circles[0, 0]), float(checker.circles[0, 1])  # its centre, vehicle frame
        grid = checker.grid
        yaw = float(grid.origin_yaw)  # the frame and sweep arrays of finish_leg (as the grid and checker convert)
        self._frame = (float(grid.origin_x), float(grid.origin_y), math.cos(yaw), math.sin(yaw), yaw)
        self._sweep = (checker.polygon, checker.prefix, checker.distance, float(grid.resolution), checker.circles)
        # the exact footprint, tested every half cell as the path validator does; its samples can
        # still miss a cell a corner clips between two of them, which the validator's own samples
        # may catch: such a path is re-planned with tests every eighth of a cell, then with the
        # footprint padded by a quarter cell (its tests cover the whole sweep); no path that fails
        # the validator's test is returned
        self._exact = checker.footprint()
        self._fallbacks = (checker.footprint(FINE_SPACING_CELLS * checker.grid.resolution),
                           _padded(checker, SWEEP_PAD_CELLS * checker.grid.resolution))
        # the footprint used for primitives, padded so sparse sub-step tests cover the sweep
        self._coarse = _padded(checker, COARSE_PAD_CELLS * checker.grid.resolution)
        self._coarse_values, self._tables_values = tuple(self._coarse), tuple(self._tables)  # the kernel's tuples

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
        weights = lattice_weights(
            self.checker.distance, res, field_size, math.ceil(nx / FIELD_CELL_LATTICES),
            math.ceil(ny / FIELD_CELL_LATTICES), threshold, float(circles[0, 2]),
            float(self.params.inflation_radius), float(self.params.cost_penalty),
        )
        return _Lattice(size, nx, ny, bins, prim_dth, prim_len, field_size, weights,
                        int(weights.max()) if weights.size else 0)

    # -- heuristics ---------------------------------------------------------------------------
    def heuristic_field(self, goal: tuple[float, float, float], complete: bool = False) -> HeuristicField:
        """The obstacle-aware 2D distance field towards a world-frame goal pose: a backward search
        from the goal that the searches expand as far as they need (``complete``: all of it now)."""
        gx, gy, gt = self.checker.grid.world_to_local(*(float(v) for v in goal))
        cx, cy = self._inscribed_centre(gx, gy, gt)
        lat = self.lattice
        cell = lat.field_size
        found = HeuristicField((float(goal[0]), float(goal[1]), float(goal[2])), cell,
                               new_state(lat.weights, int(cx / cell), int(cy / cell), cell, lat.top_weight))
        return found.complete_now() if complete else found

    def _inscribed_centre(self, x: float, y: float, th: float) -> tuple[float, float]:
        cx, cy = self._inscribed
        c, s = math.cos(th), math.sin(th)
        return x + c * cx - s * cy, y + s * cx + c * cy

    def _kernel_params(self, deadline: float, goal_heading_tolerance: float,
                       goal_position_tolerance: float) -> KernelParams:
        """The kernel's parameters (a forward search); all but the deadline are built once per
        (params, tolerances)."""
        key = (float(goal_heading_tolerance), float(goal_position_tolerance))
        kept = self._kp_memo.get(key)
        if kept is None or kept[0] is not self.params:
            kp = self._build_kernel_params(0.0, *key)
            at = KernelParams._fields.index("deadline")
            kept = self._kp_memo[key] = (self.params, tuple(kp[:at]), tuple(kp[at + 1:]))
        return KernelParams._make((*kept[1], float(deadline), *kept[2]))

    def _build_kernel_params(self, deadline: float, goal_heading_tolerance: float,
                             goal_position_tolerance: float) -> KernelParams:
        """The kernel's parameters: SearchParams' own (``SearchParams.kernel_fields``), the
        lattice's, the vehicle's and the request's."""
        lat, ck = self.lattice, self.checker
        return KernelParams(
            radius=float(ck.vehicle.min_turning_radius),
            prim_len=float(lat.prim_len),
            prim_dth=float(lat.prim_dth),
            deadline=float(deadline),
            goal_position_tolerance=float(goal_position_tolerance),
            goal_heading_tolerance=float(goal_heading_tolerance),
            lattice=float(lat.size),
            nx=int(lat.nx),
            ny=int(lat.ny),
            bins=int(lat.bins),
            field_cell=float(lat.field_size),
            inscribed_x=float(ck.circles[0, 0]),
            inscribed_y=float(ck.circles[0, 1]),
            fine_radius=float(FINE_RADIUS_REACH * ck.reach),
            time_sign=1.0,
            **self.params.kernel_fields(),
        )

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
        checked_ends: bool = False,
        tight_goals: set | None = None,
        fields: Callable[[tuple[float, float, float]], HeuristicField] | None = None,
        exhaustive: bool = True,
    ) -> SearchResult:
        """Plan from ``start`` to ``goal`` (world poses). With a heading (and position) tolerance
        the goal is a region: any pose within it ends the search. ``deadline`` is an absolute
        ``time.perf_counter()`` value; the earlier of it and ``max_planning_time`` applies.
        ``checked_ends``: the caller vouches that both poses passed ``check_pose`` on this
        planner's checker (they are not tested again). ``tight_goals``: goals known to stall a
        forward search (``_searched``), kept by the caller; a goal that does is added. ``fields``: a
        reversed search's field towards ``start`` (a shared cache), else built anew. ``exhaustive``
        False: a stalled forward search ends it (reason ``stalled``), the goal kept as tight."""
        t0 = time.perf_counter()
        start = _pose_floats("start", start)
        goal = _pose_floats("goal", goal)
        grid = self.checker.grid
        if not checked_ends:
            checks = (("start", start, PlanStatus.INVALID_START), ("goal", goal, PlanStatus.INVALID_GOAL))
            for label, pose, status in checks:
                if self.checker.pose_free_on_grid(*pose):
                    continue  # what check_pose tests on a pose of finite floats; it names the failure below
                try:
                    self.checker.check_pose(label, pose)
                except (OutOfMapError, InCollisionError) as exc:
                    return SearchResult(status, None, 0, time.perf_counter() - t0, str(exc), exc)
        local_start = grid.world_to_local(*start)
        ls = np.array(local_start)
        lg = np.array(grid.world_to_local(*goal))
        compiling = 0.0  # numba compiling (or loading) kernels on their first use: outside max_planning_time
        if heuristic is None or heuristic.goal != goal or heuristic.lattice != self.lattice.field_size:
            heuristic = self.heuristic_field(goal)
        # a search expands an incomplete field under its lock; one another search holds gives way to a
        # private fresh field towards the same goal (the same values) instead of waiting for that search
        held = not heuristic.complete and heuristic.lock.acquire(blocking=False)
        if not held and not heuristic.complete:
            heuristic = self.heuristic_field(goal)
        try:
            if not field_kernel_loaded():
                began = time.perf_counter()
                heuristic.at(-1.0, -1.0)  # compiles (or loads) the backward search on a cell outside the field
                compiling += time.perf_counter() - began
            return self._plan(t0, start, goal, local_start, ls, lg, heuristic, compiling, deadline, workspace,
                              goal_heading_tolerance, goal_position_tolerance, tight_goals, fields, exhaustive)
        finally:
            if held:
                heuristic.lock.release()

    def _plan(self, t0, start, goal, local_start, ls, lg, heuristic, compiling, deadline, workspace,
              goal_heading_tolerance, goal_position_tolerance, tight_goals=None, fields=None,
              exhaustive=True) -> SearchResult:
        """``plan`` once the field is held: the kernel runs (and its fallbacks)."""
        params = self.params
        lat = self.lattice
        ws = workspace or self._own_workspace
        state_node = ws.ensure(lat.nx * lat.ny * lat.bins)
        if not compiled(search_kernel):
            waited = wait_open(deadline)  # a cold serve: the helper compiles the kernel
            if waited is None:
                return still_compiling(t0)
            compiling += waited + self._first_kernel_run(ls, lg, heuristic, state_node, goal_heading_tolerance,
                                                         goal_position_tolerance)
        limit = t0 + compiling + params.max_planning_time
        deadline = limit if deadline is None else min(deadline, limit)
        kp = self._kernel_params(deadline, goal_heading_tolerance, goal_position_tolerance)
        first_reversed = tight_goals is not None and goal in tight_goals and reversible(kp)  # its field proves it
        if not first_reversed and heuristic.at(*self._inscribed_centre(*local_start)) == math.inf:
            return unreachable(0, t0)
        with contextlib.ExitStack() as held:  # the locks of the reversed searches' fields
            run, result = self._searched(SearchRun(ls, lg, goal, kp, heuristic, False), start, state_node, t0,
                                         tight_goals, (fields, held), exhaustive)
            run = run._replace(kp=run.kp._replace(stall_expansions=0))  # retries as before: no stall ends them
            touches = result.path is not None and not result.swept_clear  # the validator's sweep, by finish_leg
            for fallback in self._fallbacks:
                if not touches:
                    break
                retry = self._search(run, state_node, fallback, t0)
                retry.expansions += result.expansions
                result = retry
                touches = result.path is not None and not result.swept_clear
        if touches:
            result = SearchResult(PlanStatus.NO_PATH, None, result.expansions, time.perf_counter() - t0,
                                  "every path found touches an obstacle between collision samples, also with "
                                  f"tests every {self._fallbacks[0].spacing:.4f} m and with a footprint padded by "
                                  f"{self._fallbacks[1].spacing / 2:.4f} m", reason="swept_collision")
        return result

    def _searched(self, run: SearchRun, start, state_node, t0: float,
                  tight_goals: set | None, fields: tuple, exhaustive: bool = True) -> tuple[SearchRun, SearchResult]:
        """The forward search and its fallbacks when it stalls (``stall_expansions`` without
        heuristic progress: typically a goal only a few exact poses reach, pressed against a wall
        or against the lane, that the search floods around). First a reversed search from the goal
        to the start (the tight end is then its start, which it leaves with primitives instead of
        hitting it with an analytic shot), its path driven the other way; an exhausted reversed
        search proves the goal unreachable. If that stalls too, the forward search runs again
        without the stall limit (as without stall detection); not ``exhaustive``: the reversed
        search has an eighth of the stall budget (``BOUNDED_REVERSED_SHARE``), and when it stalls
        too the search ends (reason ``stalled``). A goal in ``tight_goals`` (kept by the caller: one
        request's goals that stalled a forward search) is searched reversed first. ``fields``: (``plan``'s
        ``fields``, the ExitStack holding their locks). Returns the run that gave the result and it."""
        kp = run.kp
        can_reverse, spent = reversible(kp), 0
        if can_reverse and tight_goals is not None and run.goal in tight_goals:
            back = self._reversed(run, start, *fields)
            if back is None:
                return run, unreachable(0, t0)
            result = self._search(back, state_node, self._exact, t0)
            if result.path is not None or result.reason != STALLED:
                return back, result
            spent, can_reverse = result.expansions, False
        result = self._search(run, state_node, self._exact, t0)
        result.expansions += spent
        if result.reason != STALLED:
            return run, result
        stall = kp.stall_expansions if exhaustive else max(1, kp.stall_expansions // BOUNDED_REVERSED_SHARE)
        if can_reverse and time.perf_counter() < min(kp.deadline, cutoff_cell()[0]):  # no new field when late
            back = self._reversed(run._replace(kp=kp._replace(stall_expansions=stall)), start, *fields)
            if back is None:
                return run, unreachable(result.expansions, t0)
            reversed_result = self._search(back, state_node, self._exact, t0)
            reversed_result.expansions += result.expansions
            if reversed_result.path is not None or reversed_result.reason != STALLED:
                if reversed_result.path is not None and tight_goals is not None:
                    tight_goals.add(run.goal)
                return back, reversed_result
            result = reversed_result
        if not exhaustive:  # the caller gives way; its next search towards the goal starts reversed
            if can_reverse and tight_goals is not None:
                tight_goals.add(run.goal)
            return run, result
        again = run._replace(kp=kp._replace(stall_expansions=0))
        final = self._search(again, state_node, self._exact, t0)
        final.expansions += result.expansions
        return again, final

    def _reversed(self, run: SearchRun, start, fields, held: contextlib.ExitStack) -> SearchRun | None:
        """The reversed run of ``run`` (from its goal to ``start``, the world start), None when the
        2D field towards the start proves the goal unreachable. Its field comes from ``plan``'s
        ``fields`` when given (held as ``plan`` holds its own; one another search holds gives way to
        a private fresh one), else is built anew."""
        field = fields(start) if fields is not None else None
        if field is None or field.goal != start or field.lattice != self.lattice.field_size:
            field = self.heuristic_field(start)
        if not field.complete:
            if field.lock.acquire(blocking=False):
                held.callback(field.lock.release)
            else:
                field = self.heuristic_field(start)
        if field.at(*self._inscribed_centre(*(float(v) for v in run.lg))) == math.inf:
            return None
        return SearchRun(run.lg, run.ls, start, run.kp._replace(time_sign=-1.0, tolerance=0.0), field, True)

    def _first_kernel_run(self, ls, lg, heuristic: HeuristicField, state_node, heading_tolerance: float,
                          position_tolerance: float) -> float:
        """Seconds of one kernel run that stops at its first expansion: it compiles the kernel or
        loads it from the numba cache outside ``max_planning_time``."""
        began = time.perf_counter()
        kp = self._kernel_params(began + 3600.0, heading_tolerance, position_tolerance)._replace(max_iterations=0)
        search_kernel(ls, lg, tuple(kp), tuple(heuristic.state), tuple(self._exact), tuple(self._coarse),
                      tuple(self._tables), state_node, cutoff_cell())
        return time.perf_counter() - began

    def _search(self, run: SearchRun, state_node, exact: Footprint, t0: float) -> SearchResult:
        """One kernel run with ``exact`` as the fine footprint, and its result in the world frame
        (a reversed run's path driven from the real start to the real goal)."""
        params, lat = self.params, self.lattice
        ls, lg, goal, kp = run.ls, run.lg, run.goal, run.kp
        trace, began = run_trace(), time.thread_time()
        status, goal_node, expansions, node_pose, node_parent, node_prim, _n, rs_types, rs_lengths = search_kernel(
            ls, lg, tuple(kp), tuple(run.heuristic.state), tuple(exact), self._coarse_values, self._tables_values,
            state_node, cutoff_cell())
        if trace is not None:
            trace.append(kernel_run(run, int(expansions), int(status), goal_node >= 0, began))
        elapsed = time.perf_counter() - t0
        if goal_node < 0:
            message = {
                S_EXHAUSTED: "search exhausted: goal unreachable",
                S_TIMEOUT: f"time limit reached after {expansions} expansions",
                S_ITERATIONS: f"iteration limit {params.max_iterations} reached",
                S_STALLED: f"no heuristic progress in {kp.stall_expansions} expansions",
            }[status]
            final = PlanStatus.TIMEOUT if status == S_TIMEOUT else PlanStatus.NO_PATH
            return SearchResult(final, None, expansions, elapsed, message, reason=stop_reason(status))
        # the traced path (the exact goal after a shot: sampling ends there up to rounding) in the
        # world frame, the driven primitives, and the validator's sweep of it, in one kernel call
        poses, prims, rs_nseg, clear = finish_leg(
            np.int64(goal_node), node_pose, node_parent, node_prim, lat.prim_len, lat.prim_dth, kp.radius, rs_types,
            rs_lengths, status == S_ANALYTIC, params.path_spacing, lg, self._frame, self._sweep, self.checker.reach)
        motions = self._driven(prims, rs_types, rs_lengths, rs_nseg)
        if run.reversed:
            poses, motions = reversed_poses(poses), reversed_motions(motions)
            goal = (float(poses[-1, 0]), float(poses[-1, 1]), float(poses[-1, 2]))  # the search's start: exact
        path = Path(poses, [PathPart("hybrid_astar", 0, len(poses))])
        goal_error = math.hypot(poses[-1, 0] - goal[0], poses[-1, 1] - goal[1])
        if status == S_APPROX:
            return SearchResult(PlanStatus.APPROXIMATE, path, expansions, time.perf_counter() - t0,
                                f"ended {goal_error:.3f} m from the goal (tolerance {params.tolerance:g} m)",
                                goal_error=goal_error, motions=motions, swept_clear=clear)
        note = "found by a reversed search from the goal after the forward search stalled" if run.reversed else ""
        return SearchResult(PlanStatus.OK, path, expansions, time.perf_counter() - t0, note, goal_error=goal_error,
                            motions=motions, swept_clear=clear)

    def _driven(self, prims: np.ndarray, rs_types, rs_lengths, rs_nseg: int) -> tuple:
        """The traced path's motions (``search_motions``): the primitives, the shot's first ``rs_nseg`` segments."""
        lat, radius = self.lattice, self.checker.vehicle.min_turning_radius
        return search_motions(prims.tolist(), rs_types[:rs_nseg].tolist(), rs_lengths[:rs_nseg].tolist(), radius,
                              lat.prim_len, lat.prim_dth * radius)


def _padded(checker: CollisionChecker, pad: float) -> Footprint:
    """The checker's footprint padded by ``pad``, tested every ``2 * pad`` (covers the sweep)."""
    polygon = np.ascontiguousarray(pad_polygon(checker.polygon, pad))
    reach = float(np.max(np.hypot(polygon[:, 0], polygon[:, 1])))
    return Footprint(polygon, footprint_circles(polygon), reach, 2.0 * pad)
