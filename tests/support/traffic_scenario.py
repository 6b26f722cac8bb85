"""The traffic tests' scenario and in-memory window store: vehicles on the default plant planned
with the roadmap planner, scheduled one after the other against granted windows (the tools' one
in-memory index, ``corridor.tools.traffic_windows.WindowTable``)."""

from __future__ import annotations

import functools

from corridor.core.planners import plan_route, route_request
from corridor.core.traffic.cells import CellGrid
from corridor.core.traffic.schedule import TrafficSettings
from corridor.core.traffic.timeline import path_parts
from corridor.tools.traffic_windows import WindowTable

__all__ = ["SEVEN", "WindowTable", "default_grid", "planned"]

from .service import default_backend

#: The seven-vehicle scenario of issue 25: start station -> goal station, every goal another station.
SEVEN = (("11", "20"), ("12", "24"), ("13", "18"), ("14", "22"), ("15", "19"), ("16", "23"), ("17", "21"))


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
