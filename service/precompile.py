"""Cold start on two cores: compile the Hybrid A* search kernel and the other kernels of a plan
in a helper process while the service compiles the analytic expansion and loads its plant.

numba compiles under the GIL, one kernel after another, and the search kernel (with the
Reeds-Shepp, collision, heap and heuristic kernels it calls) is most of a cold start. With an
empty numba cache, ``start()`` spawns ``python -m corridor.service.precompile``, which compiles
that kernel on a tiny synthetic map into the numba cache (``cache=True``; same
``NUMBA_CACHE_DIR``), with the heuristic field, path tracing and path check kernels. Meanwhile
this process compiles the analytic expansion (``main_first()``, a third of the search kernel;
the helper waits for it in the cache before it compiles the search kernel around it), then loads
the plant (the map kernels); ``join()`` then waits for the helper, so the first plan loads every
kernel from the cache instead of compiling it again.
With a filled cache nothing is spawned. ``CORRIDOR_PRECOMPILE=0`` turns it off.
"""

from __future__ import annotations

import logging
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

_KERNEL = "search_kernel"
_helper: subprocess.Popen | None = None
_started = 0.0


def _cache_dirs() -> list[Path]:
    """Where numba keeps the index files of our kernels: NUMBA_CACHE_DIR, else next to the
    sources, or (sources not writable) numba's user-wide cache folder."""
    configured = os.environ.get("NUMBA_CACHE_DIR")
    if configured:
        return [Path(configured)]
    user = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "numba"
    return [Path(__file__).resolve().parents[1] / "core" / "search" / "__pycache__", user]


def search_kernel_cached() -> bool:
    """True when a numba cache index of the search kernel exists (a warm cache)."""
    return any(any(d.rglob(f"*{_KERNEL}-*.nbi")) for d in _cache_dirs() if d.is_dir())


def start(log: logging.Logger) -> bool:
    """Spawn the helper when the numba cache has no search kernel (and more than one core is
    there to run it on); True when one was spawned."""
    global _helper, _started
    if _helper is not None or os.environ.get("CORRIDOR_PRECOMPILE", "1") == "0":
        return False
    if (os.cpu_count() or 1) < 2 or search_kernel_cached():
        return False
    _started = time.perf_counter()
    _helper = subprocess.Popen(
        [sys.executable, "-m", "corridor.service.precompile"],
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    log.info("empty numba cache: compiling the search kernel in helper process %d meanwhile", _helper.pid)
    return True


def other_plan_kernels() -> None:
    """Compile (or load) the kernels of a plan and its reply that run outside the search kernel:
    the heuristic field, path tracing, motion checks and clearance, each on a trivial input of
    the planner's argument types."""
    import numpy as np

    from corridor.core.collision import outline_clearance
    from corridor.core.heuristic import distance_field
    from corridor.core.path import motion_problems
    from corridor.core.reeds_shepp import MAX_SEGMENTS
    from corridor.core.search.trace import trace_path

    distance_field(np.ones((2, 2), dtype=np.uint16), 0, 0, 1.0)
    motion_problems(np.zeros((2, 4)), 0.1, 1.0)
    outline_clearance(np.zeros((1, 4)), np.zeros((4, 2)), np.ones((2, 2)), 1.0)
    trace_path(0, np.zeros((1, 3)), np.full(1, -1, dtype=np.int32), np.full(1, -1, dtype=np.int8), 0.1, 0.1, 1.0,
               np.zeros(MAX_SEGMENTS, dtype=np.int64), np.zeros(MAX_SEGMENTS), 0, 0.05)


def join(log: logging.Logger, timeout: float = 600.0) -> None:
    """Wait for the helper (if one runs). A failed helper only costs time: the first plan
    compiles what is missing itself."""
    global _helper
    if _helper is None:
        return
    try:
        _, err = _helper.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        _helper.kill()
        _, err = _helper.communicate()
    if _helper.returncode == 0:
        used = resource.getrusage(resource.RUSAGE_CHILDREN)
        log.info(
            "helper compiled the search kernel in %.1f s (%.1f s CPU; this process %.1f s CPU so far)",
            time.perf_counter() - _started, used.ru_utime + used.ru_stime, time.process_time(),
        )
    else:
        tail = (err or "").strip().splitlines()[-1:] or ["no output"]
        log.warning("search kernel helper failed (exit %s): %s", _helper.returncode, tail[0])
    _helper = None


def _tiny_search():
    """A planner on a tiny map with a wall between start and goal, its goal, a precomputed
    heuristic field and the kernel parameters: the service's argument types, trivial work."""
    import numpy as np

    from corridor.core.collision import CollisionChecker
    from corridor.core.grid_map import GridMap
    from corridor.core.heuristic import HeuristicField
    from corridor.core.hybrid_astar import HybridAStar, SearchParams
    from corridor.core.vehicle import Vehicle

    occupied = np.zeros((60, 60), dtype=np.uint8)
    occupied[:, 29:31] = 1
    checker = CollisionChecker(GridMap(occupied, 0.05), Vehicle.rectangle(0.4, 0.3, 0.1, 0.4))
    planner = HybridAStar(checker, SearchParams(max_iterations=50, max_planning_time=60.0))
    goal = (2.5, 1.5, 0.0)
    field = HeuristicField(goal, planner.lattice.field_size, np.zeros(planner.lattice.weights.shape))
    return planner, goal, field


def _kernel_params(planner):
    return planner._kernel_params(time.perf_counter() + 60.0, 0.0, 0.0)  # noqa: SLF001 - the kernel's own types


def abandon() -> None:
    """Stop a helper still running (the service stops before it needed it)."""
    global _helper
    if _helper is not None:
        _helper.kill()
        _helper.communicate()
        _helper = None


def compile_analytic() -> None:
    """Compile the analytic expansion (Reeds-Shepp candidates, sorting, motion tests), about a
    third of the search kernel, in this process (the main one, before it loads the plant)."""
    import numpy as np

    from corridor.core.collision import new_scratch
    from corridor.core.reeds_shepp import MAX_SEGMENTS
    from corridor.core.search.analytic import analytic_completion

    planner, goal, _field = _tiny_search()
    exact = planner._exact  # noqa: SLF001
    analytic_completion(0.5, 1.5, 0.0, 1, *goal, _kernel_params(planner), exact, planner._tables,  # noqa: SLF001
                        new_scratch(exact.polygon), np.zeros(MAX_SEGMENTS, dtype=np.int64), np.zeros(MAX_SEGMENTS))


def _analytic_cached() -> bool:
    return any(any(d.rglob("*analytic_completion-*.nbi")) for d in _cache_dirs() if d.is_dir())


def compile_search_kernel(wait_for_analytic: float = 60.0) -> None:
    """The helper's work: compile the other kernels of a plan (:func:`other_plan_kernels`) and the
    heuristic cost (Reeds-Shepp distance), then, once the main process has put the analytic
    expansion into the cache (at most ``wait_for_analytic`` s), run the search kernel once: it
    compiles around the cached analytic expansion with the service's argument types and stops at
    its iteration limit."""
    from corridor.core.search.heuristics import heuristic_cost

    other_plan_kernels()  # first: they need no map, and meanwhile the main process caches the map kernels
    planner, goal, field = _tiny_search()
    heuristic_cost(0.5, 1.5, 0.0, *goal, field.values, _kernel_params(planner))
    until = time.perf_counter() + wait_for_analytic
    while not _analytic_cached() and time.perf_counter() < until:
        time.sleep(0.05)
    planner.plan((0.5, 1.5, 0.0), goal, heuristic=field)


def main_first(log: logging.Logger) -> None:
    """In the main process right after ``start()`` spawned a helper: compile the analytic
    expansion (the helper's search kernel then loads it from the cache). Nothing without a helper."""
    if _helper is None:
        return
    from .startup_log import compile_log

    log.info("compiling the analytic expansion kernels here while the helper compiles the rest of the search")
    try:
        with compile_log(log):
            compile_analytic()
    except Exception:  # noqa: BLE001 - only a speed-up: the helper compiles it itself after its wait
        log.warning("compiling the analytic expansion ahead failed", exc_info=True)


if __name__ == "__main__":
    compile_search_kernel()
    sys.exit(0)
