"""The traffic tests' scenario and in-memory window store: vehicles on the default plant planned
with the roadmap planner, scheduled one after the other against a dict of granted windows."""

from __future__ import annotations

import functools
from collections.abc import Iterable

from corridor.core.planners import plan_route, route_request
from corridor.core.traffic.cells import CellGrid
from corridor.core.traffic.schedule import TrafficSettings
from corridor.core.traffic.timeline import path_parts
from corridor.core.traffic.windows import Window

from .service import default_backend

#: The seven-vehicle scenario of issue 25: start station -> goal station, every goal another station.
SEVEN = (("11", "20"), ("12", "24"), ("13", "18"), ("14", "22"), ("15", "19"), ("16", "23"), ("17", "21"))


class WindowDict:
    """Granted windows per resource, the way a reservation store keeps them (test double of the
    store contract, not of the scheduler)."""

    def __init__(self) -> None:
        self.by_resource: dict[str, list[Window]] = {}

    def lookup_for(self, vehicle: str):
        """The scheduler's ``WindowLookup`` of ``vehicle``: other vehicles' windows ending after ``after``."""
        def lookup(resources: Iterable[str], after: float) -> dict[str, list[Window]]:
            out = {}
            for r in resources:
                rows = [w for w in self.by_resource.get(r, ()) if w.vehicle != vehicle and w.end > after]
                if rows:
                    out[r] = sorted(rows, key=lambda w: w.start)
            return out
        return lookup

    def grant(self, vehicle: str, windows: Iterable[Window], truncate_at: float) -> None:
        """The vehicle's windows ending after ``truncate_at`` end there, then ``windows`` are added."""
        for r, rows in self.by_resource.items():
            kept = []
            for w in rows:
                if w.vehicle == vehicle and w.end > truncate_at:
                    if w.start >= truncate_at:
                        continue
                    w = Window(w.vehicle, w.resource, w.start, truncate_at, w.plan_id)
                kept.append(w)
            self.by_resource[r] = kept
        for w in windows:
            self.by_resource.setdefault(w.resource, []).append(w)

    def clashes(self) -> list[tuple[Window, Window]]:
        """Pairs of windows of different vehicles on one resource that overlap."""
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


@functools.cache
def planned(start: str, goal: str):
    """The roadmap path of ``start -> goal`` on the default plant and its schedule parts."""
    plant = default_backend().plant
    result = plan_route(plant, route_request(start, goal, "roadmap"))
    assert result.ok, result.error
    return result.path, path_parts(result.path, plant.profile(None).speeds)


def default_grid(cell: float = TrafficSettings.cell) -> CellGrid:
    """The traffic grid of the default plant."""
    return CellGrid.of_plant(default_backend().plant, cell)
