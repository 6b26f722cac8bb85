"""The outside space-time check on hand-built tracks whose overlaps are known geometrically."""

from __future__ import annotations

import math

import numpy as np
import pytest

from corridor.core.vehicle import Vehicle
from corridor.tools.spacetime_check import TimedTrack, overlaps, poses_at

#: 2.0 m long, 1.0 m wide, reference point 0.5 m ahead of the rear edge: front 1.5, rear 0.5.
FORKLIFT = Vehicle.rectangle(2.0, 1.0, 0.5, 2.0)


def straight(vehicle: str, a: tuple, b: tuple, t0: float, t1: float, n: int = 41) -> TimedTrack:
    """Drive from a to b (x, y) at constant speed over [t0, t1], heading along the line."""
    theta = math.atan2(b[1] - a[1], b[0] - a[0])
    s = np.linspace(0.0, 1.0, n)
    poses = np.column_stack([a[0] + s * (b[0] - a[0]), a[1] + s * (b[1] - a[1]), np.full(n, theta)])
    return TimedTrack(vehicle, poses, t0 + s * (t1 - t0))


def test_a_crossing_is_found_when_both_are_at_the_junction():
    a = straight("a", (-10, 0), (10, 0), 0.0, 20.0)
    b = straight("b", (0, -10), (0, 10), 0.0, 20.0)
    found = overlaps([a, b], FORKLIFT)
    assert len(found) == 1
    hit = found[0]
    assert (hit.a, hit.b) == ("a", "b")
    assert hit.start < 10.0 < hit.end
    # b one minute later passes a junction a has left long ago
    assert overlaps([a, straight("b", (0, -10), (0, 10), 60.0, 80.0)], FORKLIFT) == []


def test_a_head_on_starts_when_the_fronts_touch():
    a = straight("a", (-10, 0), (10, 0), 0.0, 20.0)
    b = straight("b", (10, 0), (-10, 0), 0.0, 20.0)
    found = overlaps([a, b], FORKLIFT)
    assert len(found) == 1
    # fronts at -8.5 + t and 8.5 - t touch at t = 8.5; sampled every 0.05 s
    assert 8.5 - 1e-9 <= found[0].start <= 8.55 + 1e-9
    # ... and (driving through each other) part when the rears pass: -10.5 + t = 10.5 - t
    assert 10.45 - 1e-9 <= found[0].end <= 10.5 + 1e-9


def test_a_vehicle_standing_at_its_goal_is_hit_by_a_later_plan():
    a = straight("a", (-10, 0), (0, 0), 0.0, 10.0)  # then stands at (0, 0) heading 0 to the end
    b = straight("b", (0, -10), (0, 10), 20.0, 40.0)  # crosses (0, 0) at t = 30
    found = overlaps([a, b], FORKLIFT)
    assert len(found) == 1 and found[0].start > 20.0 and found[0].start < 30.0 < found[0].end
    # with a next plan leaving at t = 15 (away along +x), a is gone when b passes
    a_next = straight("a", (0, 0), (20, 0), 15.0, 25.0)
    assert overlaps([a_next, a, b], FORKLIFT) == []
    # ... but a next plan leaving after b passed keeps a standing there through the crossing
    a_late = straight("a", (0, 0), (20, 0), 50.0, 60.0)
    assert len(overlaps([a, a_late, b], FORKLIFT)) == 1


def test_a_vehicle_stands_at_its_start_until_its_first_timed_pose():
    a = straight("a", (0, 0), (20, 0), 30.0, 50.0)  # stands at (0, 0) from t = 0 to 30
    b = straight("b", (0, -10), (0, 10), 0.0, 20.0)  # crosses (0, 0) at t = 10
    assert len(overlaps([a, b], FORKLIFT)) == 1


@pytest.mark.parametrize("theta", [0.0, 0.7, -2.3])
def test_near_misses_one_centimetre_apart_are_not_overlaps(theta):
    c, s = math.cos(theta), math.sin(theta)
    side = np.array([-s, c])
    ahead = np.array([c, s])

    def track(name: str, origin: np.ndarray, heading: float, t0: float = 0.0) -> TimedTrack:
        poses = np.array([[*origin, heading], [*origin, heading]])
        return TimedTrack(name, poses, np.array([t0, t0 + 5.0]))

    # side by side, same heading: widths 1.0, centre lines 1.01 apart -> 1 cm gap
    a = track("a", np.zeros(2), theta)
    assert overlaps([a, track("b", 1.01 * side, theta)], FORKLIFT) == []
    assert len(overlaps([a, track("b", 0.99 * side, theta)], FORKLIFT)) == 1
    # nose to nose: fronts 1.5 m ahead of each reference point, 1 cm between the noses
    assert overlaps([a, track("b", 3.01 * ahead, theta + math.pi)], FORKLIFT) == []
    assert len(overlaps([a, track("b", 2.99 * ahead, theta + math.pi)], FORKLIFT)) == 1
    # a corner 1 cm off the other's side (rotated 45 degrees, inside the bounding circles)
    corner_gap = 0.5 + 0.5 * math.sqrt(2) + 0.01
    assert overlaps([a, track("b", corner_gap * side, theta + math.pi / 4)], FORKLIFT) == []
    # a head-on run that stops 1 cm short: a drives to x = -1.505, b to x = 1.505 (fronts 1 cm apart)
    run_a = straight("a", (-10, 0), (-1.505, 0), 0.0, 8.5)
    run_b = straight("b", (10, 0), (1.505, 0), 0.0, 8.5)
    assert overlaps([run_a, run_b], FORKLIFT) == []


def test_heading_is_interpolated_the_short_way_round():
    t = np.array([0.0, 1.0])
    poses = np.array([[0.0, 0.0, 3.0], [1.0, 0.0, -3.0]])
    mid = poses_at(t, poses, np.array([0.5]))[0]
    assert mid[0] == pytest.approx(0.5)
    assert abs(abs(mid[2]) - math.pi) < 0.05  # through pi, not through 0


def test_bad_tracks_are_refused_naming_the_vehicle():
    with pytest.raises(ValueError, match="t of vehicle v7"):
        TimedTrack("v7", np.zeros((3, 4)), np.array([0.0, 2.0, 1.0]))
    with pytest.raises(ValueError, match="v8"):
        TimedTrack("v8", np.zeros((3, 4)), np.zeros(2))


def test_the_issue_target_seven_vehicles_there_and_back_reserved_never_overlap():
    """Issue 25's first target, through this check: seven vehicles at seven stations of the default
    plant depart at once to the seven others, each sent back from its goal 1 s after its arrival."""
    from corridor.core.plant import default_plant_path, load_plant
    from corridor.core.traffic.cells import CellGrid
    from corridor.core.traffic.schedule import TrafficSettings, schedule, standing_windows
    from corridor.tools.traffic_reserved import timeline_of
    from corridor.tools.traffic_routes import RouteBook, sites_for
    from corridor.tools.traffic_windows import WindowTable

    plant = load_plant(default_plant_path())
    book = RouteBook(plant, sites_for(plant, 7, 0))
    index = {site.target: i for i, site in enumerate(book.sites)}
    missions = {f"v{k}": (index[str(11 + k)], index[str(18 + k)]) for k in range(7)}
    settings = TrafficSettings()
    grid = CellGrid.of_plant(plant, settings.cell)
    table = WindowTable()
    for v, (a, _) in missions.items():
        table.grant(v, list(standing_windows(grid, book.profile, book.sites[a].pose, 0.0, v, settings)), 0.0)
    reserved: list[TimedTrack] = []
    plain: list[TimedTrack] = []

    def drive(v: str, a: int, b: int, depart: float) -> float:
        route = book.route(a, b)
        plan = schedule(grid, book.profile, route.poses, route.parts, depart, v, table.lookup_for(v), settings)
        table.grant(v, plan.windows, depart)
        t, poses = timeline_of(plan, route.poses)
        reserved.append(TimedTrack(v, poses, t))
        return plan.arrive_at

    arrivals = {v: drive(v, a, b, 10.0) for v, (a, b) in missions.items()}
    for v in sorted(missions, key=arrivals.get):
        a, b = missions[v]
        drive(v, b, a, arrivals[v] + 1.0)
        there = book.route(a, b)
        plain.append(TimedTrack(v, there.poses, 10.0 + there.tau))
        back = book.route(b, a)
        plain.append(TimedTrack(v, back.poses, 10.0 + there.duration + 1.0 + back.tau))
    assert overlaps(reserved, plant.profile().vehicle) == []
    assert overlaps(plain, plant.profile().vehicle), "plain plans overlap there (else this test cannot fail)"


def _standing(name: str, x: float, y: float, theta: float, t0: float = 0.0, t1: float = 30.0) -> TimedTrack:
    return TimedTrack(name, np.array([[x, y, theta], [x, y, theta]]), np.array([t0, t1]))


@pytest.mark.parametrize("kernel", ["numba", "numpy"])
def test_a_planted_overlap_in_a_crowd_is_found_by_both_kernels(kernel):
    """40 vehicles standing 4 m apart (no overlap: 1.5 m reach each), one driving along a row:
    exactly the vehicles it passes over are found, each once, while it is on them."""
    crowd = [_standing(f"s{i:02d}", 4.0 * (i % 8), 4.0 * (i // 8), 0.3 * i) for i in range(40)]
    assert overlaps(crowd, FORKLIFT, kernel=kernel) == []
    runner = straight("r", (-5.0, 4.0), (34.0, 4.0), 0.0, 39.0, n=391)  # along row 1 at 1 m/s
    found = overlaps([*crowd, runner], FORKLIFT, kernel=kernel)
    assert sorted(o.b for o in found) == [f"s{i:02d}" for i in range(8, 16)]  # pairs by name: ("r", "s..")
    for o in found:
        x = 4.0 * (int(o.b[1:]) % 8)
        assert o.a == "r" and o.start - 5.0 - 3.0 < x < o.end - 5.0 + 3.0  # the runner at x = t - 5


def test_the_kernels_agree_on_a_simulated_fleet():
    """The numba kernel (sort and sweep) and the numpy reference (every pair) find the same runs
    on plain plans of a simulated fleet, which do overlap."""
    from corridor.core.plant import default_plant_path, load_plant
    from corridor.tools.traffic_routes import RouteBook, sites_for
    from corridor.tools.traffic_sim import Simulation

    plant = load_plant(default_plant_path())
    book = RouteBook(plant, sites_for(plant, 8, 7))
    out = Simulation(book, 8, 180.0, 7, True).run()
    fast = overlaps(out.tracks, book.profile.vehicle, kernel="numba")
    assert fast, "plain plans of this fleet overlap (else this test cannot fail)"
    assert fast == overlaps(out.tracks, book.profile.vehicle, kernel="numpy")


def test_an_unknown_kernel_is_refused_by_name():
    with pytest.raises(ValueError, match="kernel"):
        overlaps([_standing("a", 0, 0, 0), _standing("b", 9, 0, 0)], FORKLIFT, kernel="gpu")
