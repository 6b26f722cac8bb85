"""What the scheduler derives from a path alone (``corridor.core.traffic.schedule.prepare``: its
free-running pose times, wait points, touched cells and their names) and the cells the stand
check reads (``pruning.body_cells``), kept per path so that a plan-cache hit or a zone-route
alternative scheduled again (another departure, other windows) skips them (docs/traffic.md,
*Service*). Keyed by the plant version, the profile and a digest of the poses and parts, so a
changed path is never served a stale preparation."""

from __future__ import annotations

import hashlib
import threading
from collections import OrderedDict
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from corridor.core.traffic.cells import CellGrid
from corridor.core.traffic.schedule import PreparedPath, TrafficSettings, prepare

from .pruning import BodyCells, body_cells

#: Paths kept (least recently used dropped beyond).
MAX_PATHS = 2048


def path_key(poses: np.ndarray, parts: Sequence[tuple]) -> bytes:
    """A digest of a path as the scheduler takes it: its poses' bytes and its parts (kind, bounds,
    speed profile)."""
    h = hashlib.blake2b(np.ascontiguousarray(poses, dtype=np.float64).tobytes(), digest_size=16)
    h.update(repr([(k, a, b, p) for k, a, b, p in parts]).encode())
    return h.digest()


class PreparedPaths:
    """An LRU of what is derived from a path alone, per (what, plant version, profile, path):
    ``PreparedPath`` (``prepared``) and the stand check's ``BodyCells`` (``body``); thread-safe."""

    def __init__(self, max_paths: int = MAX_PATHS) -> None:
        self._kept: OrderedDict[tuple[str, str, str, bytes], Any] = OrderedDict()
        self._lock = threading.Lock()
        self.max_paths = max_paths
        self.hits = self.misses = 0

    def _get(self, key: tuple[str, str, str, bytes], make: Callable[[], Any]) -> Any:
        with self._lock:
            found = self._kept.get(key)
            if found is not None:
                self._kept.move_to_end(key)
                self.hits += 1
                return found
        made = make()
        with self._lock:
            self.misses += 1
            self._kept[key] = made
            while len(self._kept) > self.max_paths:
                self._kept.popitem(last=False)
        return made

    def get(self, version: str, profile_key: str, grid: CellGrid, profile, poses: np.ndarray,
            parts: Sequence[tuple], settings: TrafficSettings) -> PreparedPath:
        """The preparation of ``poses``/``parts`` on ``grid`` for ``profile`` (made on a miss)."""
        key = ("prepared", version, profile_key, path_key(poses, parts))
        return self._get(key, lambda: prepare(grid, profile, poses, parts, settings))

    def body(self, version: str, profile_key: str, grid: CellGrid, poses: np.ndarray, parts: Sequence[tuple],
             points: np.ndarray) -> BodyCells:
        """The cells the path's body certainly covers (``pruning.body_cells``; ``points``: the
        profile's ``body_points`` at the desk's margin)."""
        key = ("body", version, profile_key, path_key(poses, parts))
        return self._get(key, lambda: body_cells(grid, poses, points))
