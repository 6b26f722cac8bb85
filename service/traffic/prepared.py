"""What the scheduler derives from a path alone (``corridor.core.traffic.schedule.prepare``: its
free-running pose times, wait points, touched cells and their names) and the cells the stand
check reads (``pruning.body_cells``), kept per plan so that a plan-cache hit or a zone-route
alternative scheduled again (another departure, other windows) skips them (docs/traffic.md,
*Service*). Keyed by the plan object itself (the plan cache's and the alternatives book's entries
are kept, unchanged, for as long as they serve) and the plant version: an entry kept here holds
its plan, so its key is never reused by another plan."""

from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from corridor.core.traffic.cells import CellGrid
from corridor.core.traffic.schedule import PreparedPath, TrafficSettings, prepare

from .pruning import BodyCells, body_cells

#: Plans kept (least recently used dropped beyond).
MAX_PATHS = 512


class PreparedPaths:
    """An LRU of what is derived from a plan's path alone, per (what, plant version, plan):
    ``PreparedPath`` (``prepared``) and the stand check's ``BodyCells`` (``body``); thread-safe."""

    def __init__(self, max_paths: int = MAX_PATHS) -> None:
        self._kept: OrderedDict[tuple[str, str, int], tuple[object, Any]] = OrderedDict()
        self._lock = threading.Lock()
        self.max_paths = max_paths
        self.hits = self.misses = 0

    def _get(self, what: str, version: str, plan: object, make: Callable[[], Any]) -> Any:
        key = (what, version, id(plan))
        with self._lock:
            found = self._kept.get(key)
            if found is not None and found[0] is plan:
                self._kept.move_to_end(key)
                self.hits += 1
                return found[1]
        made = make()
        with self._lock:
            self.misses += 1
            self._kept[key] = (plan, made)  # holds the plan: its id stays its own while kept
            self._kept.move_to_end(key)
            while len(self._kept) > self.max_paths:
                self._kept.popitem(last=False)
        return made

    def get(self, version: str, plan: object, grid: CellGrid, profile, poses: np.ndarray,
            parts: Sequence[tuple], settings: TrafficSettings) -> PreparedPath:
        """The preparation of ``plan``'s ``poses``/``parts`` on ``grid`` for ``profile`` (made on a miss)."""
        return self._get("prepared", version, plan, lambda: prepare(grid, profile, poses, parts, settings))

    def body(self, version: str, plan: object, grid: CellGrid, poses: np.ndarray, points: np.ndarray) -> BodyCells:
        """The cells ``plan``'s body certainly covers (``pruning.body_cells``; ``points``: its
        profile's ``body_points`` at the desk's margin)."""
        return self._get("body", version, plan, lambda: body_cells(grid, poses, points))
