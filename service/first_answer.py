"""Cold start with prepared legs: answer station pairs before the search kernel is compiled.

When every plant ``serve`` loads has a prepared-leg snapshot beside it (``corridor plant
prepare``; ``corridor.service.leg_snapshot``), a station pair is answered with no search at all: the
first answer needs only the kernels of loading a plant and of checking and measuring a path. On
an empty numba cache the compile is then split differently from ``corridor.service.precompile``'s
default split (which makes the first answer wait for the search kernel):

- this process (:func:`main_load_kernels`): the map kernels of loading a plant (obstacle
  distance, footprint prefix rows, lattice weights, grid frame) on a tiny map and the path checks
  and time profile of an answer (motion and joint checks, cusps, speed runs), then it waits for
  the helper's continuous footprint check before it loads the plants (a plant's validation and
  the snapshot's leg checks run it), and for the helper's clearance kernel before its warm-up plan;
- the helper (:func:`helper_chain`): the continuous footprint check first (its longest kernel, on
  arrays of a checker's types: it needs no map kernel), the clearance kernel, then the
  whole search chain (Reeds-Shepp words, motion test, analytic expansion, heuristic, the search
  kernel) and the background kernels.

Meanwhile searches wait at ``corridor.core.search.kernel_gate`` (:func:`hold_searches`), so this
process never compiles the search kernel too; the gate opens once the kernel is in the cache.
A snapshot refused at load only costs time: the first plan then waits at the gate for the
helper's search kernel."""

from __future__ import annotations

import logging
import sys
import threading
import time
from collections.abc import Iterable

from . import precompile

#: numba cache index names of what each side waits for from the other
_FOOTPRINT_CHECK = ("collision_path.path_segment_collisions",)
_LOAD_MAP_KERNELS = ("distance.obstacle_distance", "collision._row_prefix", "heuristic.lattice_weights")
_ANSWER_TAIL = ("collision_path.bounded_outline_clearance",)


def snapshots_for(plants: Iterable[str]) -> bool:
    """True when every plant file (none given: the embedded default plant) has a snapshot written
    by this corridor version beside it (the plant version is checked when the plant is loaded)."""
    from importlib import resources

    from corridor.service.leg_snapshot_file import written_here

    paths = list(plants) or [str(resources.files("corridor.maps") / "default_plant.yaml")]
    return all(written_here(path) for path in paths)


def _tiny_checker():
    """A collision checker on a tiny map with the service's argument types (the map kernels)."""
    import numpy as np

    from corridor.core.collision import CollisionChecker
    from corridor.core.grid_map import GridMap
    from corridor.core.vehicle import Vehicle

    occupied = np.zeros((60, 60), dtype=np.uint8)
    occupied[:, 29:31] = 1
    return CollisionChecker(GridMap(occupied, 0.05), Vehicle.rectangle(0.4, 0.3, 0.1, 0.4))


def main_load_kernels(wait: float = 60.0) -> None:
    """This process's share before it loads the plants: the map kernels of a plant's load and the
    path checks of an answer, then (at most ``wait`` s) the helper's continuous footprint check."""
    import numpy as np

    from corridor.core.path import count_cusps, joints_within, motion_problems
    from corridor.core.search import HybridAStar, SearchParams
    from corridor.core.timing import _merge_runs, _speed_runs

    checker = _tiny_checker()
    HybridAStar(checker, SearchParams(max_iterations=50, max_planning_time=60.0))  # the lattice weights
    checker.grid.poses_world_to_local(np.zeros((1, 4)))  # the frame kernel of a plant's load
    motion_problems(np.zeros((2, 4)), 0.1, 1.0)
    joints_within(np.zeros((2, 4)), np.array([1]), 0.1, 0.1)
    count_cusps(np.zeros((3, 4)))
    _merge_runs(np.zeros(2), np.ones(2))  # the time profile of an answer
    _speed_runs(np.ones(2), np.zeros(2), np.ones(2), 0.3, 1.0, 0.5)
    precompile._wait_cached(_FOOTPRINT_CHECK, wait)  # noqa: SLF001 - the split's own wait


def await_answer_kernels(wait: float = 60.0) -> bool:
    """Wait (at most ``wait`` s) until the helper has cached the clearance kernel of an answer,
    so the warm-up plan loads it instead of compiling it here too."""
    return precompile._wait_cached(_ANSWER_TAIL, wait)  # noqa: SLF001


def main_first(log: logging.Logger) -> None:
    """In this process right after ``precompile.start(first_answer=True)`` spawned a helper:
    compile this process's share (:func:`main_load_kernels`). Nothing without a helper."""
    if not precompile.compiles_in_background():
        return
    from .startup_log import compile_log

    log.info("prepared legs beside every plant: compiling the map and answer kernels here while the helper "
             "compiles the footprint check, then the search kernel (station pairs are answered before it is ready)")
    try:
        with compile_log(log):
            main_load_kernels()
    except Exception:  # noqa: BLE001 - only a speed-up: what is missing compiles where it is used
        log.warning("compiling kernels ahead of the helper failed", exc_info=True)


def _footprint_check() -> None:
    """Compile the continuous footprint check on arrays of a checker's types (no map kernel needed)."""
    import numpy as np

    from corridor.core.collision_path import path_segment_collisions

    path_segment_collisions(np.zeros((2, 3)), np.zeros((4, 2)), np.zeros((60, 61), dtype=np.int32),
                            np.zeros((60, 60)), 0.05, np.zeros((3, 3)), 0.5)


def answer_tail_kernels() -> None:
    """Compile (or load) the kernel that measures an answer's clearance, on trivial inputs of
    the service's argument types."""
    import numpy as np

    from corridor.core.collision import bounded_outline_clearance

    bounded_outline_clearance(np.zeros((1, 3)), np.zeros((4, 2)), np.zeros((2, 3)), 1.0, np.ones((2, 2)), 1.0, 0.5)


def helper_chain(wait: float = 60.0) -> None:
    """The helper's work: the continuous footprint check, the clearance kernel of an answer,
    then (once this process has cached the map kernels, at most ``wait`` s) the search chain and
    the background kernels (``precompile``'s, each compiled here: the main process compiles none
    of them)."""
    _footprint_check()
    answer_tail_kernels()
    precompile._tiny_rs_candidates()  # noqa: SLF001 - needs no map
    precompile._wait_cached(_LOAD_MAP_KERNELS, wait)  # noqa: SLF001
    planner = precompile._tiny_search()[0]  # noqa: SLF001 - the field kernels
    precompile._motion_test(planner)  # noqa: SLF001
    precompile.compile_analytic()
    precompile.other_plan_kernels()  # path tracing (the rest is cached by now)
    precompile.compile_search_kernel(wait=0.0)  # everything it waits for is cached here already


def hold_searches(log: logging.Logger, timeout: float = 600.0) -> None:
    """Close the search gate until the helper has cached the search kernel (or is gone): a
    thread opens it then. Nothing without a helper."""
    from corridor.core.search import kernel_gate

    if not precompile.compiles_in_background():
        return
    kernel_gate.hold()
    began = time.perf_counter()

    def open_when_cached() -> None:
        try:
            cached = precompile._wait_cached((f"kernel.{precompile._KERNEL}",), timeout)  # noqa: SLF001
        finally:
            kernel_gate.release()
        log.info("search kernel %s after %.1f s: searches go on", "cached by the helper" if cached
                 else "not cached (the helper is gone); a search compiles it here", time.perf_counter() - began)

    threading.Thread(target=open_when_cached, name="search-gate", daemon=True).start()


if __name__ == "__main__":
    helper_chain()
    sys.exit(0)
