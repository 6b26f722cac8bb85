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


def test_a_vehicle_standing_in_the_way_is_sent_on_out_of_the_way():
    """v01 is refused the parking pose in front of station 11 (v00 stands there with no plan to
    leave): the fleet manager sends v00 on, to every free site, those off v01's refused route first."""
    plant = load_plant(default_plant_path())
    x, y, theta = plant.station("11").pose[:3]
    front = (float(x), round(float(y) + 1.3, 3), float(theta))
    sites = [_station(plant, "11"), _station(plant, "16"), Site("parking 2", front, front),
             _station(plant, "12"), _station(plant, "13"), _station(plant, "14")]
    book = RouteBook(plant, sites)
    sim = ReservedSimulation(book, 2, 0.0, 7, False, starts=[0, 1])
    sim.setup()
    v00, v01 = sim.cars
    assert not sim.depart(v01, 2, book.route(1, 2), 0.0)  # its goal is held open-ended by v00
    assert sim.blocker["v01"][0] == "v00"
    sim.retry_time(v01, 0.0)
    assert "v00" in sim.sent_on and "v01" in sim.waiters["v00"]
    v00.order = [2, 3, 4, 5, 1, 0]
    refused = set(sim.prepared(book.route(1, 2)).names)
    in_the_way = [s for s in v00.order if s in (2, 3, 4, 5) and sim.site_cells(s) & refused]
    out_of_the_way = [s for s in v00.order if s in (2, 3, 4, 5) and s not in in_the_way]
    assert 2 in in_the_way and out_of_the_way  # the refused goal is in the way, station 14 (A2) is not
    assert sim.candidates(v00) == out_of_the_way + in_the_way  # every free site, off the refused route first
    sim.send_on = False
    assert sim.candidates(v00) == [2, 3, 4]  # without: the first CANDIDATES of its draw
    sim.send_on = True
    assert sim.depart(v00, 3, book.route(0, 3), 0.0)
    assert "v00" not in sim.sent_on


def test_sent_on_vehicles_keep_the_fleet_moving_without_conflicts(planted):
    row = run_mode(planted, "reserved", 2, 300.0, 7, True, starts=[0, 1])
    assert row["missions"] > 0 and row["conflicts"] == 0 and row["deadlocks"] == 0
