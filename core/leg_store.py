"""Prepared legs: the Hybrid A* legs between fixed roadmap poses of one vehicle profile, searched
once without request obstacles and kept, bounded, for every later request (docs/planners.md,
"Prepared legs").

A leg joins two fixed poses of the plant (a station's detachment or attachment pose, a lane's
start or end, a lane node); the set is finite per plant and profile. ``corridor.core.leg_preparation``
fills the store before (or while) the service is ready; ``plan_route`` fills it on demand for a
leg not prepared yet. Each profile of a Plant has its own store, so a store is keyed by plant
version and profile by construction (a reload builds a new Plant). The stored legs were found by
the search on the profile's own checker and re-checked with it before they were stored, so a
request without obstacles uses them as they are; with obstacles, ``plan_route`` checks the leg's
swept footprint against them (continuous check) and searches afresh only when they touch it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .lru import LRUCache, LRUStats
from .part_geometry import PartGeometry

Pose = tuple[float, float, float]
LegKey = tuple[Pose, Pose]


@dataclass(frozen=True)
class PreparedLeg:
    """One stored leg: its poses (N, 4, read-only), exact geometry, and what its search cost."""

    poses: np.ndarray
    geometry: PartGeometry | None
    expansions: int
    search_ms: float

    @property
    def nbytes(self) -> int:
        """Memory held: the pose array, the geometry's motions and a fixed overhead."""
        motions = len(self.geometry.motions) if self.geometry is not None else 0
        return int(self.poses.nbytes) + 96 * motions + 512


class LegStore:
    """A bounded, thread-safe store of prepared legs (``LRUCache`` by entries and bytes)."""

    def __init__(self, max_entries: int, max_bytes: int) -> None:
        self._lru = LRUCache(max_entries, max_bytes, lambda leg: leg.nbytes)
        self.prepared_s: float | None = None  # seconds the last preparation took (None: not prepared)

    def get(self, key: LegKey) -> PreparedLeg | None:
        """The leg from ``key[0]`` to ``key[1]``, or None."""
        return self._lru.get(key)

    def put(self, key: LegKey, leg: PreparedLeg) -> None:
        """Keep ``leg`` (its poses made read-only)."""
        leg.poses.setflags(write=False)
        self._lru.put(key, leg)

    def __len__(self) -> int:
        return len(self._lru)

    def items(self) -> list[tuple[LegKey, PreparedLeg]]:
        """Every stored (key, leg), least recently used first (a copy)."""
        return self._lru.snapshot()

    @property
    def nbytes(self) -> int:
        """Bytes held now."""
        return self._lru.bytes

    @property
    def enabled(self) -> bool:
        """False when the store's limits keep nothing (``max_entries`` 0)."""
        return self._lru.max_entries > 0

    def clear(self) -> int:
        """Drop every leg (returns how many)."""
        self.prepared_s = None
        return self._lru.clear()

    def stats(self) -> LRUStats:
        """Entries, bytes, hits, misses, evictions and limits."""
        return self._lru.stats()
