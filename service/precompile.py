"""Cold start on two cores: split the numba kernels of a first plan between this process and a
helper process, so that each kernel compiles once and both cores compile all the time.

numba compiles under the GIL, one kernel after another; a kernel's callees compile inside it
unless they are already compiled or in the numba cache (``cache=True``, same ``NUMBA_CACHE_DIR``).
With an empty numba cache, ``start()`` spawns ``python -m corridor.service.precompile``:

- the helper (:func:`compile_search_kernel`): the Reeds-Shepp candidates, the heuristic cost, the
  search kernel's small callees, then the search kernel itself (the longest chain);
- this process meanwhile (``main_first()``, :func:`compile_main_share`): the map kernels, the motion
  test, the analytic expansion, then the other kernels of a plan (path tracing, heuristic field,
  path checks); then it loads the plant.

Each side waits (briefly, polling the cache's index files) for a kernel the other side compiles
before the step that calls it, so it loads it instead of compiling it too. ``join()`` then waits
for the helper, and the first plan loads every kernel from the cache. ``serve`` joins with
``first_plan=True``: it goes on as soon as the search kernel is cached, while the helper compiles
the kernels no first plan needs (:func:`background_kernels`: the complete backward search of the
prepared fixed goals, the traffic scheduler's cell kernels) into the cache in the background; the
background preparation joins the helper before it starts. With a filled cache nothing is
spawned. ``CORRIDOR_PRECOMPILE=0`` turns it off. ``tests/test_startup.py`` checks the split.
When every plant has a prepared-leg snapshot, ``start(first_answer=True)`` spawns
``corridor.service.first_answer``'s helper instead: station pairs need no search kernel then.
"""

from __future__ import annotations

import contextlib
import logging
import os
import resource
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

_KERNEL = "search_kernel"
_helper: subprocess.Popen | None = None
_started = 0.0
_first_answer = False  # the helper runs first_answer's split
_joining = threading.Event()  # a thread waits in join(): abandon() only kills the helper then


def _cache_dirs() -> list[Path]:
    """Where numba keeps the index files of our kernels: NUMBA_CACHE_DIR, else in the
    ``__pycache__`` folder next to each source (anywhere below ``core/``), or (sources not
    writable) numba's user-wide cache folder."""
    configured = os.environ.get("NUMBA_CACHE_DIR")
    if configured:
        return [Path(configured)]
    user = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "numba"
    return [Path(__file__).resolve().parents[1] / "core", user]


def search_kernel_cached() -> bool:
    """True when a numba cache index of the search kernel exists (a warm cache)."""
    return any(any(d.rglob(f"*{_KERNEL}-*.nbi")) for d in _cache_dirs() if d.is_dir())


def start(log: logging.Logger, first_answer: bool = False) -> bool:
    """Spawn the helper when the numba cache has no search kernel (and more than one core is
    there to run it on); True when one was spawned. ``first_answer``: the plants have prepared-leg
    snapshots, so the first answers need no search kernel (``corridor.service.first_answer``'s split)."""
    global _helper, _started, _first_answer
    if _helper is not None or os.environ.get("CORRIDOR_PRECOMPILE", "1") == "0":
        return False
    if (os.cpu_count() or 1) < 2 or search_kernel_cached():
        return False
    _started, _first_answer = time.perf_counter(), first_answer
    _helper = subprocess.Popen(
        [sys.executable, "-m", "corridor.service.first_answer" if first_answer else "corridor.service.precompile"],
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    log.info("empty numba cache: compiling the search kernel in helper process %d meanwhile", _helper.pid)
    return True


def other_plan_kernels() -> None:
    """Compile (or load) the kernels of a plan and its reply that run outside the search kernel:
    path tracing, motion checks and clearance (the heuristic field's backward search compiles
    with the map kernels, ``_tiny_search``), each on a trivial input of
    the planner's argument types."""
    import numpy as np

    from corridor.core.collision import bounded_outline_clearance
    from corridor.core.grid_map import GridMap
    from corridor.core.path import count_cusps, joints_within, motion_problems
    from corridor.core.reeds_shepp import MAX_SEGMENTS
    from corridor.core.search.trace import finish_leg, trace_path
    from corridor.core.timing import _merge_runs, _speed_runs

    motion_problems(np.zeros((2, 4)), 0.1, 1.0)
    joints_within(np.zeros((2, 4)), np.array([1]), 0.1, 0.1)
    count_cusps(np.zeros((3, 4)))
    _merge_runs(np.zeros(2), np.ones(2))
    _speed_runs(np.ones(2), np.zeros(2), np.ones(2), 0.3, 1.0, 0.5)
    bounded_outline_clearance(np.zeros((1, 3)), np.zeros((4, 2)), np.zeros((2, 3)), 1.0, np.ones((2, 2)), 1.0, 0.5)
    trace_path(0, np.zeros((1, 3)), np.full(1, -1, dtype=np.int32), np.full(1, -1, dtype=np.int8), 0.1, 0.1, 1.0,
               np.zeros(MAX_SEGMENTS, dtype=np.int64), np.zeros(MAX_SEGMENTS), 0, 0.05)
    planner = _tiny_search()[0]
    finish_leg(np.int64(0), np.zeros((1, 3)), np.full(1, -1, dtype=np.int32), np.full(1, -1, dtype=np.int8), 0.1, 0.1,
               1.0, np.zeros(MAX_SEGMENTS, dtype=np.int64), np.zeros(MAX_SEGMENTS), False, 0.05, np.zeros(3),
               planner._frame, planner._sweep, planner.checker.reach)
    grid = GridMap(np.zeros((1, 1), dtype=np.uint8), 1.0)
    grid.poses_local_to_world(grid.poses_world_to_local(np.zeros((1, 4))))  # the frame kernels


def background_kernels() -> None:
    """The kernels no first plan needs, which the helper compiles after the search kernel while
    the service answers: the complete backward search of the prepared fixed goals and the traffic
    scheduler's cell kernels (reserved plans)."""
    complete_field_kernels()
    traffic_kernels()


def traffic_kernels() -> None:
    """Compile (or load) the traffic scheduler's cell kernels: one tiny schedule."""
    from corridor.core.traffic.schedule import warm

    warm()


def compiles_in_background() -> bool:
    """True while a helper runs that will cache :func:`background_kernels` (``serve`` then leaves
    them to it instead of compiling them before ready)."""
    return _helper is not None and _helper.poll() is None


def complete_field_kernels() -> None:
    """Compile (or load) the backward search that completes a heuristic field at once
    (``field_search.expand_all``: the prepared fixed goals), on the tiny map."""
    planner, goal, _field = _tiny_search()
    planner.heuristic_field(goal, complete=True)


def join(log: logging.Logger, timeout: float = 600.0, *, first_plan: bool = False) -> None:
    """Wait for the helper (if one runs). With ``first_plan``, only until the search kernel is in
    the numba cache (the kernels of a first plan are then all there): the helper goes on with
    :func:`background_kernels`, and a later ``join()`` waits for it. A failed helper only costs
    time: the first plan compiles what is missing itself."""
    global _helper
    if _helper is None:
        return
    if first_plan and _wait_cached((f"kernel.{_KERNEL}",), timeout) and _helper.poll() is None:
        log.info("helper cached the search kernel in %.1f s; it compiles the kernels no first plan "
                 "needs in the background (process %d)", time.perf_counter() - _started, _helper.pid)
        return
    _joining.set()
    try:
        _, err = _helper.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        _helper.kill()
        _, err = _helper.communicate()
    finally:
        _joining.clear()
    if _helper is None:  # abandoned meanwhile
        return
    if _helper.returncode == 0:
        used = resource.getrusage(resource.RUSAGE_CHILDREN)
        log.info(
            "helper compiled its kernels in %.1f s (%.1f s CPU; this process %.1f s CPU so far)",
            time.perf_counter() - _started, used.ru_utime + used.ru_stime, time.process_time(),
        )
    else:
        tail = (err or "").strip().splitlines()[-1:] or ["no output"]
        log.warning("kernel compile helper failed (exit %s): %s", _helper.returncode, tail[0])
    _helper = None


def _tiny_search():
    """A planner on a tiny map with a wall between start and goal, its goal and heuristic field
    (its backward search compiled on a first lookup): the service's argument types, trivial work."""
    import numpy as np

    from corridor.core.collision import CollisionChecker
    from corridor.core.grid_map import GridMap
    from corridor.core.search import HybridAStar, SearchParams
    from corridor.core.vehicle import Vehicle

    occupied = np.zeros((60, 60), dtype=np.uint8)
    occupied[:, 29:31] = 1
    checker = CollisionChecker(GridMap(occupied, 0.05), Vehicle.rectangle(0.4, 0.3, 0.1, 0.4))
    planner = HybridAStar(checker, SearchParams(max_iterations=50, max_planning_time=60.0))
    goal = (2.5, 1.5, 0.0)
    field = planner.heuristic_field(goal)
    field.at(0.5, 1.5)
    return planner, goal, field


def _kernel_params(planner):
    return planner._kernel_params(time.perf_counter() + 60.0, 0.0, 0.0)  # noqa: SLF001 - the kernel's own types


def abandon() -> None:
    """Stop a helper still running (the service stops before it needed it)."""
    global _helper
    helper, _helper = _helper, None
    if helper is not None:
        helper.kill()
        if not _joining.is_set():  # else the joining thread's communicate() returns and reaps it
            helper.communicate()


def _tiny_rs_candidates() -> None:
    """Compile the Reeds-Shepp candidate words (needs no map): a third of the analytic expansion."""
    import numpy as np

    from corridor.core.reeds_shepp import MAX_CANDIDATES, MAX_SEGMENTS, rs_candidates

    rs_candidates(0.0, 0.0, 0.0, 1.0, 0.5, 0.3, 0.4, np.empty((MAX_CANDIDATES, MAX_SEGMENTS), dtype=np.int64),
                  np.empty((MAX_CANDIDATES, MAX_SEGMENTS)), np.empty(MAX_CANDIDATES, dtype=np.int64))


def _motion_test(planner) -> None:
    """Compile the continuous motion test (covering circles, exact polygon raster) of a primitive."""
    from corridor.core.collision import motion_free, new_scratch

    exact = planner._exact  # noqa: SLF001 - the kernel's own argument types
    motion_free(0.5, 1.5, 0.0, 0, 0.1, 0.4, exact, planner._tables, new_scratch(exact.polygon))  # noqa: SLF001


def compile_analytic(*, tight: bool = True) -> None:
    """Compile the analytic expansion (Reeds-Shepp candidates, word costs, motion tests) on a tiny
    map: the kernel's shots, ``tight`` also the one towards a pressed goal (the helper's in the
    default split, so the main process's share stays shorter than the helper's chain)."""
    from corridor.core.search.analytic import analytic_completion, tight_goal_completion

    for shot in (analytic_completion, tight_goal_completion) if tight else (analytic_completion,):
        _tiny_shot(shot)


def _tiny_shot(shot) -> None:
    """One call of an analytic shot kernel with the search kernel's argument types."""
    import numpy as np

    from corridor.core.collision import new_scratch
    from corridor.core.reeds_shepp import MAX_SEGMENTS

    planner, goal, _field = _tiny_search()
    exact = planner._exact  # noqa: SLF001
    shot(0.5, 1.5, 0.0, 1, *goal, _kernel_params(planner), exact, planner._tables,  # noqa: SLF001
         new_scratch(exact.polygon), np.zeros(MAX_SEGMENTS, dtype=np.int64), np.zeros(MAX_SEGMENTS))


def _search_callees(planner, wait: float) -> None:
    """Compile the small kernels the search kernel calls, with its argument types, while the main
    process compiles the analytic expansion; the motion test of a node after the main process has
    cached the motion test of a primitive (at most ``wait`` s). ``tests/test_startup.py`` checks
    that the search kernel then compiles nothing it calls (a changed signature here would)."""
    import numpy as np

    from corridor.core.collision import new_scratch
    from corridor.core.heap import heap_pop, heap_push
    from corridor.core.search.analytic import analytic_countdown
    from corridor.core.search.costs import primitive_cost, proximity
    from corridor.core.search.kernel import _drop, _in_lattice, _now, _state_id, _test_node
    from corridor.core.search.nodes import TESTED, grown, new_nodes, primitive_of

    kp = _kernel_params(planner)
    exact, coarse, grid = planner._exact, planner._coarse, planner._tables  # noqa: SLF001
    nodes = grown(new_nodes(2), np.int64(1))
    keys, items = np.empty(4), np.empty(4, dtype=np.int64)
    keys, items, size = heap_push(keys, items, np.int64(0), 1.0, np.int64(0))
    heap_pop(keys, items, size)
    _state_id(0.5, 0.5, 0.0, kp)
    _in_lattice(0.5, 0.5, kp)
    proximity(0.5, 0.5, 0.0, exact.circles, grid.distance, grid.resolution, kp.inflation_radius)
    primitive_cost(0.1, 0, 1, 0, 1, 0.0, kp)
    primitive_of(np.int64(0))
    nodes.state[0] = 0
    _drop(nodes.closed, nodes.state, np.int64(0), np.zeros(1, dtype=np.int32))
    _now()
    analytic_countdown(1.0, kp)
    _wait_cached(_MOTION_TEST, wait)
    nodes.check[0] = TESTED  # returns at once; compiling it is the point
    _test_node(nodes.pose, nodes.parent, nodes.prim, nodes.fine, nodes.check, np.int64(0), kp, exact, coarse, grid,
               new_scratch(exact.polygon))


# numba cache index names (module.function) each side waits for before the step that calls them
_MAP_KERNELS = ("distance.obstacle_distance", "collision._row_prefix", "heuristic.lattice_weights",
                "field_search.field_value")
_RS_CANDIDATES = ("reeds_shepp.rs_candidates",)
_ANALYTIC = ("analytic.analytic_completion",)  # the main process's; the tight shot is the helper's
_MOTION_TEST = ("collision.motion_free",)


def _cached(names: tuple[str, ...]) -> bool:
    dirs = [d for d in _cache_dirs() if d.is_dir()]
    return all(any(any(d.rglob(f"{name}-*.nbi")) for d in dirs) for name in names)


def _other_gone(parent: int) -> bool:
    """In the main process: the helper has exited; in the helper: its parent (``parent``) has."""
    if _helper is not None:
        return _helper.poll() is not None
    return os.getppid() != parent


def _wait_cached(names: tuple[str, ...], timeout: float) -> bool:
    """Wait (at most ``timeout`` s) until the other process has put these kernels into the numba
    cache, so this one loads them instead of compiling them too; False on a timeout (then this
    process compiles them itself: only time is lost). It stops waiting at once when the other
    process is gone: the helper exited (in the main process) or the main process did (the helper
    then belongs to init)."""
    until = time.perf_counter() + timeout
    parent = os.getppid()
    while not _cached(names):
        if _other_gone(parent) or time.perf_counter() > until:
            return False
        time.sleep(0.05)
    return True


def compile_search_kernel(wait: float = 60.0) -> None:
    """The helper's work, the longest chain of a cold start: the Reeds-Shepp candidates (no map
    needed), then (once the main process has cached the map kernels) the heuristic cost, then
    (once it has cached the analytic expansion, at most ``wait`` s each) the shot towards a
    pressed goal and one run of the search kernel on a tiny map: it compiles around the cached
    kernels with the service's argument types and stops at its iteration limit; then
    :func:`background_kernels`."""
    from corridor.core.search.heuristics import heuristic_cost

    _tiny_rs_candidates()
    _wait_cached(_MAP_KERNELS, wait)
    planner, goal, field = _tiny_search()
    heuristic_cost(0.5, 1.5, 0.0, *goal, field.state, _kernel_params(planner))
    _search_callees(planner, wait)
    _wait_cached(_ANALYTIC, wait)
    from corridor.core.search.analytic import tight_goal_completion

    _tiny_shot(tight_goal_completion)  # around the main process's cached shot callees
    planner.plan((0.5, 1.5, 0.0), goal, heuristic=field)
    background_kernels()


def compile_main_share(wait: float = 60.0) -> None:
    """The main process's share, meanwhile: the map kernels (a tiny map), the motion test, the
    analytic expansion around the helper's cached Reeds-Shepp candidates (waiting at most
    ``wait`` s for them), then the kernels of a plan outside the search (:func:`other_plan_kernels`)."""
    planner, _goal, _field = _tiny_search()
    _motion_test(planner)
    _wait_cached(_RS_CANDIDATES, wait)
    compile_analytic(tight=False)
    other_plan_kernels()


@contextlib.contextmanager
def split_compile(log: logging.Logger) -> Iterator[None]:
    """Around a CLI command's plant loading (``plan``, ``warm``): on an empty numba cache, split
    compiling the kernels of a plan with the helper as ``serve`` does (``start``, ``main_first``,
    then ``join`` after the block), so the plans after it load them from the cache; otherwise nothing."""
    if start(log):
        main_first(log)
    try:
        yield
        join(log)
    finally:
        abandon()


def main_first(log: logging.Logger) -> None:
    """In the main process right after ``start()`` spawned a helper: compile the main process's
    share (:func:`compile_main_share`); the helper's search kernel then loads it from the cache.
    Nothing without a helper."""
    if _helper is None:
        return
    from .startup_log import compile_log

    log.info("compiling the map, motion-test and analytic expansion kernels here while the helper "
             "compiles the search kernel around them")
    try:
        with compile_log(log):
            compile_main_share()
    except Exception:  # noqa: BLE001 - only a speed-up: the helper and the first plan compile what is missing
        log.warning("compiling kernels ahead of the helper failed", exc_info=True)


def first_answer_mode() -> bool:
    """True while a helper runs ``corridor.service.first_answer``'s split."""
    return _first_answer and compiles_in_background()


if __name__ == "__main__":
    compile_search_kernel()
    sys.exit(0)
