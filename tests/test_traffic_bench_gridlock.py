"""The bench's gridlock count: a vehicle standing idle, wanting a mission that is never granted,
is counted (the deadlock count, missions under way that never end, does not see it)."""

from __future__ import annotations

import pytest

from corridor.core.plant import default_plant_path, load_plant
from corridor.tools.bench_traffic import run_mode
from corridor.tools.traffic_reserved import ReservedSimulation
from corridor.tools.traffic_routes import RouteBook, Site
from corridor.tools.traffic_sim import GRIDLOCK_S, Simulation


def _station(plant, name: str) -> Site:
    return Site(f"station {name}", name, tuple(float(v) for v in plant.station(name).pose[:3]))


@pytest.fixture(scope="module")
def planted() -> RouteBook:
    """Three sites: station 11, station 16 and a parking pose 1.3 m in front of station 11, whose
    footprint overlaps station 11's. Two vehicles: v00 at station 11, v01 at station 16. Whichever
    of the overlapping pair v00 stands on, the one free site is the other of the pair, so v01's
    goal is always held open-ended by v00 and v01 never gets a reserved mission."""
    plant = load_plant(default_plant_path())
    x, y, theta = plant.station("11").pose[:3]
    front = (float(x), round(float(y) + 1.3, 3), float(theta))
    assert plant.profile().checker.pose_free(*front)
    return RouteBook(plant, [_station(plant, "11"), _station(plant, "16"), Site("parking 2", front, front)])


def test_a_vehicle_never_granted_a_mission_counts_as_gridlocked(planted):
    seconds = GRIDLOCK_S + 300.0
    out = ReservedSimulation(planted, 2, seconds, 7, False, starts=[0, 1]).run()
    assert out.missions > 0  # v00 goes back and forth between its two overlapping sites
    assert out.deadlocks == 0  # every mission under way ends: the old count saw nothing
    assert out.gridlocked == 1 and out.longest_idle_s == pytest.approx(seconds - 0.01)
    plain = Simulation(planted, 2, seconds, 7, False, starts=[0, 1]).run()
    assert plain.gridlocked == 0 and plain.longest_idle_s < GRIDLOCK_S  # uncoordinated, v01 does drive


def test_the_bench_row_reports_the_gridlock(planted):
    row = run_mode(planted, "reserved", 2, GRIDLOCK_S + 300.0, 7, False, starts=[0, 1])
    assert row["gridlocked"] == 1 and row["deadlocks"] == 0 and row["conflicts"] == 0
    assert row["longest_idle_s"] > GRIDLOCK_S
    short = run_mode(planted, "reserved", 2, GRIDLOCK_S - 60.0, 7, False, starts=[0, 1])
    assert short["gridlocked"] == 0  # idle, but not for longer than GRIDLOCK_S within the run
