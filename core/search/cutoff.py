"""Deadlines imposed on a thread's searches from outside: a shutting-down service cuts its
workers' running kernels with ``cut_searches``. Every thread has one cell (a float64 array of
one element, ``inf`` when not cut) that its searches pass to the kernel, which reads it at each
deadline check (every 64 expansions)."""

from __future__ import annotations

import math
import threading
from collections.abc import Iterable

import numpy as np

_lock = threading.Lock()
_cells: dict[int, np.ndarray] = {}


def cutoff_cell(thread_id: int | None = None) -> np.ndarray:
    """The cut-deadline cell of ``thread_id`` (default: this thread)."""
    ident = threading.get_ident() if thread_id is None else thread_id
    with _lock:
        cell = _cells.get(ident)
        if cell is None:
            cell = _cells[ident] = np.full(1, math.inf)
        return cell


def cut_searches(thread_ids: Iterable[int], at: float) -> int:
    """Make every search on the threads ``thread_ids`` (running now or started later) end by
    ``at`` (a ``time.perf_counter()`` value) with a timeout. Returns how many threads were cut;
    ``release_cut`` lifts it for a thread."""
    cut = 0
    for ident in thread_ids:
        cell = cutoff_cell(ident)
        if cell[0] > at:
            cell[0] = at
            cut += 1
    return cut


def release_cut(thread_id: int) -> None:
    """Forget the cut of ``thread_id`` (call when that thread ends: thread ids are reused)."""
    with _lock:
        _cells.pop(thread_id, None)
