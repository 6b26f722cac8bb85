"""The kernel runs of one plan: which way a run searches (``SearchRun``), why a run without a
path stopped (``stop_reason``), and a reversed run's result driven forward.

A reversed search runs from the real goal to the real start (``KernelParams.time_sign`` -1,
every motion priced in the gear it will be driven in) and finds the same kind of curve a forward
search would; driving it the other way round keeps every pose (so its footprint, curvature and
sweep) and flips each motion's gear."""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from typing import NamedTuple

import numpy as np

from ..errors import DEADLINE, ITERATION_LIMIT, UNREACHABLE
from ..heuristic import HeuristicField
from ..part_geometry import Motion
from .params import S_EXHAUSTED, S_ITERATIONS, S_STALLED, S_TIMEOUT, KernelParams, PlanStatus, SearchResult

#: SearchResult.reason of a stalled run (only ever seen inside ``HybridAStar._plan``).
STALLED = "stalled"
_REASONS = {S_EXHAUSTED: UNREACHABLE, S_TIMEOUT: DEADLINE, S_ITERATIONS: ITERATION_LIMIT, S_STALLED: STALLED}


class SearchRun(NamedTuple):
    """One search of a plan: from local pose ``ls`` to ``lg`` (world ``goal``) with ``kp`` and the
    2D field towards ``goal``; ``reversed``: from the real goal to the real start."""

    ls: np.ndarray
    lg: np.ndarray
    goal: tuple[float, float, float]
    kp: KernelParams
    heuristic: HeuristicField
    reversed: bool


class KernelRun(NamedTuple):
    """One kernel run as ``traced_runs`` records it: which way, its expansions, how it ended
    (``SearchResult.reason``, or ``ok``), its thread CPU time and its stall budget."""

    reversed: bool
    expansions: int
    outcome: str
    cpu_ms: float
    stall_expansions: int


_TRACE = threading.local()  # .runs: the list ``traced_runs`` fills on this thread


@contextmanager
def traced_runs() -> Iterator[list[KernelRun]]:
    """Record every kernel run of this thread's plans while the block runs (benchmarks:
    ``corridor bench core --hard``'s timeline of the slowest plans)."""
    runs: list[KernelRun] = []
    before = getattr(_TRACE, "runs", None)
    _TRACE.runs = runs
    try:
        yield runs
    finally:
        _TRACE.runs = before


def run_trace() -> list[KernelRun] | None:
    """The list ``traced_runs`` fills on this thread, None when no block traces."""
    return getattr(_TRACE, "runs", None)


def kernel_run(run: SearchRun, expansions: int, status: int, found: bool, began: float) -> KernelRun:
    """The ``KernelRun`` record of ``run``, which ended with kernel ``status`` (``found``: a path)
    after ``expansions``; ``began``: ``time.thread_time()`` before it."""
    return KernelRun(run.reversed, expansions, "ok" if found else stop_reason(status),
                     (time.thread_time() - began) * 1000.0, int(run.kp.stall_expansions))


def reversible(kp: KernelParams) -> bool:
    """True when a run with ``kp`` has a reversed fallback: reverse gear allowed, an exact goal."""
    return kp.allow_reverse and kp.goal_position_tolerance == 0.0 and kp.goal_heading_tolerance == 0.0


def stop_reason(status: int) -> str:
    """The ``SearchResult.reason`` of a kernel outcome without a path."""
    return _REASONS[status]


def unreachable(expansions: int, t0: float) -> SearchResult:
    """NO_PATH because the 2D field proves that no corridor wide enough joins start and goal."""
    return SearchResult(PlanStatus.NO_PATH, None, expansions, time.perf_counter() - t0,
                        "goal unreachable: no free corridor wide enough for the vehicle connects start and goal",
                        reason=UNREACHABLE)


def reversed_poses(poses: np.ndarray) -> np.ndarray:
    """Rows (x, y, theta, direction) of a path driven from its last pose to its first: the poses
    in reverse order; a row's direction is the gear of the motion leaving it (the last row repeats
    the one before), so row j takes minus the gear of the motion that left row n - 2 - j."""
    out = np.ascontiguousarray(poses[::-1], dtype=np.float64)
    n = out.shape[0]
    if n >= 2:
        out[: n - 1, 3] = -poses[n - 2 :: -1, 3]
        out[n - 1, 3] = out[n - 2, 3]
    return out


def reversed_motions(motions: tuple | None) -> tuple | None:
    """``search_motions``' (motions, analytic_from) of a reversed search, driven forward: the
    motions in reverse order, each in the other gear (a signed curvature keeps its sign: the
    heading changes by curvature x signed length). The shot is then the first motions, which
    ``analytic_from`` (the index from which on they are the shot) cannot say: None."""
    if motions is None:
        return None
    driven, _analytic_from = motions
    return tuple(Motion(m.curvature, m.length, -m.gear) for m in reversed(driven)), None
