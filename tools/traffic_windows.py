"""The one in-memory window index of the traffic tools and tests: granted windows per resource and
per vehicle, answering the scheduler's ``WindowLookup``. Used by ``corridor bench traffic``'s
reserved mode, the scheduler latency bench and the traffic tests (the reservation store proper,
with its conflict check and persistence, is ``corridor.service.reservations``)."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import replace
from typing import Any


def _start(window: Any) -> float:
    return window.start


class WindowTable:
    """Granted windows per resource and per vehicle, no conflict check of its own (the callers
    grant what the scheduler returned; ``overlapping`` and ``clashes`` find any overlap)."""

    def __init__(self) -> None:
        self.by_resource: dict[str, list[Any]] = {}
        self.by_vehicle: dict[str, list[Any]] = {}

    def lookup_for(self, vehicle: str):
        """The ``WindowLookup`` of ``vehicle``: other vehicles' windows ending after ``after``, by start."""

        def lookup(resources: Iterable[str], after: float) -> dict[str, list[Any]]:
            found = {}
            held = self.by_resource
            for r in resources:
                rows = held.get(r)
                if rows:
                    rows = [w for w in rows if w.vehicle != vehicle and w.end > after]
                    if rows:
                        found[r] = sorted(rows, key=_start)
            return found

        return lookup

    def replace_windows(self, vehicle: str, windows: Iterable[Any]) -> None:
        """``vehicle``'s windows become ``windows``."""
        for w in self.by_vehicle.get(vehicle, ()):
            rows = self.by_resource[w.resource]
            rows.remove(w)
            if not rows:  # no empty lists: lookups skip unheld resources at one dict probe
                del self.by_resource[w.resource]
        self.by_vehicle[vehicle] = list(windows)
        for w in self.by_vehicle[vehicle]:
            self.by_resource.setdefault(w.resource, []).append(w)

    def grant(self, vehicle: str, windows: Iterable[Any], truncate_at: float) -> None:
        """Contract 2's ``grant`` without the conflict check: the vehicle's own windows ending after
        ``truncate_at`` end there (dropped when they start at or after it), then ``windows`` are added."""
        kept = [w if w.end <= truncate_at else replace(w, end=truncate_at)
                for w in self.by_vehicle.get(vehicle, ()) if w.start < truncate_at]
        self.replace_windows(vehicle, kept + list(windows))

    def clashes(self, vehicle: str, skip: set[str]) -> set[str]:
        """Vehicles (not in ``skip``) holding a window that overlaps one of ``vehicle``'s."""
        found = set()
        for w in self.by_vehicle.get(vehicle, ()):
            for o in self.by_resource.get(w.resource, ()):
                if o.vehicle != vehicle and o.vehicle not in skip and o.start < w.end and w.start < o.end:
                    found.add(o.vehicle)
        return found

    def overlapping(self) -> list[tuple[Any, Any]]:
        """Every pair of windows of different vehicles on one resource that overlap (open intervals)."""
        found = []
        for rows in self.by_resource.values():
            rows = sorted(rows, key=lambda w: w.start)
            for i, a in enumerate(rows):
                for b in rows[i + 1:]:
                    if b.start >= a.end:
                        break
                    if a.vehicle != b.vehicle:
                        found.append((a, b))
        return found

    def count(self) -> int:
        """The number of windows held."""
        return sum(len(rows) for rows in self.by_resource.values())

    def expire(self, before: float) -> None:
        """Drop the windows ending before ``before``."""
        for vehicle, windows in list(self.by_vehicle.items()):
            if any(w.end < before for w in windows):
                self.replace_windows(vehicle, [w for w in windows if w.end >= before])
