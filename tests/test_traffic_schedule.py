"""The traffic scheduler (corridor.core.traffic.schedule) on the default plant: waits make plans'
cell windows disjoint, an independent space-time check (tests/support/spacetime.py, exact
footprints every 0.05 s) finds no overlap where unscheduled plans overlap, Blocked names the holder."""

from __future__ import annotations

import numpy as np
import pytest
from support.spacetime import TimedTrack, cells_under, overlaps, poses_at, world_polygon
from support.traffic_scenario import SEVEN, WindowTable, default_grid, planned

from corridor.core.errors import InputError
from corridor.core.path import validate_path
from corridor.core.planners import route_request
from corridor.core.planners.route_alternatives import zone_route_paths
from corridor.core.planners.validation import step_limit
from corridor.core.traffic.schedule import (
    Blocked,
    TimedPlan,
    TrafficSettings,
    alternatives,
    schedule,
    standing_windows,
    time_path,
)
from corridor.core.traffic.timeline import path_parts, wait_points

T0 = 1_800_000_000.0
SETTINGS = TrafficSettings()


def _plan(store: WindowTable, vehicle: str, start: str, goal: str, depart_at: float,
          settings: TrafficSettings = SETTINGS) -> TimedPlan:
    path, parts = planned(start, goal)
    from support.service import default_backend

    profile = default_backend().plant.profile(None)
    timed = schedule(default_grid(settings.cell), profile, path.poses, parts, depart_at, vehicle,
                     store.lookup_for(vehicle), settings, f"{vehicle}:{start}>{goal}")
    store.grant(vehicle, timed.windows, depart_at)
    return timed


def _track(start: str, goal: str, timed: TimedPlan) -> TimedTrack:
    path, _ = planned(start, goal)
    return TimedTrack(path.poses, timed.t, tuple((w.index, w.start, w.duration) for w in timed.waits))


def _plain(start: str, goal: str, depart_at: float) -> TimedTrack:
    path, parts = planned(start, goal)
    return TimedTrack(path.poses, time_path(path.poses, [p[:3] for p in parts], [p[3] for p in parts], depart_at))


def _assert_timed(start: str, goal: str, timed: TimedPlan, depart_at: float) -> None:
    path, parts = planned(start, goal)
    assert len(timed.t) == len(path.poses) and timed.t[0] >= depart_at and np.all(np.diff(timed.t) >= 0)
    assert timed.arrive_at == pytest.approx(timed.t[-1])
    allowed = set(wait_points([p[:3] for p in parts], len(path.poses)))
    assert all(w.index in allowed and w.duration > 0 for w in timed.waits)
    per_cell: dict[str, list] = {}
    for w in timed.windows:
        assert w.start >= depart_at and w.end > w.start
        per_cell.setdefault(w.resource, []).append((w.start, w.end))
    for rows in per_cell.values():  # a vehicle's own windows on one cell are merged: disjoint
        rows.sort()
        assert all(a[1] < b[0] for a, b in zip(rows, rows[1:], strict=False))


def _stand_at_starts(store: WindowTable, missions, since: float) -> None:
    from support.service import default_backend

    plant = default_backend().plant
    for vehicle, (start, _goal) in missions.items():
        store.grant(vehicle, standing_windows(default_grid(), plant.profile(None), plant.stations[start].pose, since,
                                              vehicle, SETTINGS), since)


def test_head_on_in_one_corridor_waits_until_the_corridor_is_free(default_plant):
    missions = {"a": ("11", "15"), "b": ("14", "12")}  # A1 -> A2 and A2 -> A1: corridor C1 both ways
    store = WindowTable()
    _stand_at_starts(store, missions, T0 - 5)
    timed = {v: _plan(store, v, s, g, T0) for v, (s, g) in missions.items()}
    for v, (s, g) in missions.items():
        _assert_timed(s, g, timed[v], T0)
    assert not timed["a"].waits and timed["b"].waits and sum(w.duration for w in timed["b"].waits) > 1.0
    assert store.overlapping() == []
    polygon = default_plant.profile(None).vehicle.footprint
    tracks = {v: [_track(s, g, timed[v])] for v, (s, g) in missions.items()}
    assert overlaps(tracks, polygon) == []
    plain = {v: [_plain(s, g, T0)] for v, (s, g) in missions.items()}
    assert overlaps(plain, polygon), "unscheduled head-on plans should overlap (else this test cannot fail)"
    _assert_windows_hold_the_footprint("b", tracks["b"], timed["b"], polygon)


def _assert_windows_hold_the_footprint(vehicle: str, tracks: list[TimedTrack], timed: TimedPlan,
                                       polygon: np.ndarray) -> None:
    """At random times from depart_at to past the arrival (waits included), every cell under the
    exact footprint lies in one of the plan's windows on it."""
    held: dict[str, list] = {}
    for w in timed.windows:
        held.setdefault(w.resource, []).append((w.start, w.end))
    times = np.sort(np.random.default_rng(7).uniform(T0, timed.arrive_at + 20.0, 200))
    for when, pose in zip(times.tolist(), poses_at(tracks, times), strict=True):
        for name in cells_under(world_polygon(polygon, pose), default_grid()):
            assert any(a <= when <= b for a, b in held.get(name, ())), f"{vehicle}: {name} at t={when - T0:.2f} s"


def test_seven_vehicles_there_and_on_again_never_overlap(default_plant):
    missions = {f"v{i}": pair for i, pair in enumerate(SEVEN)}
    store = WindowTable()
    _stand_at_starts(store, missions, T0 - 5)
    tracks: dict[str, list[TimedTrack]] = {v: [] for v in missions}
    plain: dict[str, list[TimedTrack]] = {v: [] for v in missions}
    arrivals = {}
    for v, (start, goal) in missions.items():
        timed = _plan(store, v, start, goal, T0)
        _assert_timed(start, goal, timed, T0)
        tracks[v].append(_track(start, goal, timed))
        plain[v].append(_plain(start, goal, T0))
        arrivals[v] = timed.arrive_at
    assert any(tr[0].waits for tr in tracks.values())
    for v in sorted(missions, key=arrivals.get):  # each sent on (back to its start) 1 s after its arrival
        start, goal = missions[v]
        timed = _plan(store, v, goal, start, arrivals[v] + 1.0)
        _assert_timed(goal, start, timed, arrivals[v] + 1.0)
        tracks[v].append(_track(goal, start, timed))
        plain[v].append(_plain(goal, start, plain[v][0].t[-1] + 1.0))
    assert store.overlapping() == []
    polygon = default_plant.profile(None).vehicle.footprint
    assert overlaps(tracks, polygon, step=0.05) == []
    assert overlaps(plain, polygon, step=0.05), "the plain plans should overlap (else this test cannot fail)"


def test_a_goal_held_open_ended_is_blocked_naming_the_holder(default_plant):
    store = WindowTable()
    _stand_at_starts(store, {"parked": ("20", "20")}, T0 - 5)
    with pytest.raises(Blocked) as caught:
        _plan(store, "mover", "11", "20", T0)
    held = {w.resource for rows in store.by_resource.values() for w in rows}
    assert caught.value.vehicle == "parked" and caught.value.resource in held
    assert caught.value.resource.split("/")[0] == default_plant.stations["20"].zone
    assert "parked" in str(caught.value) and "open-ended" in caught.value.reason


def test_no_schedule_within_the_horizon_is_blocked(default_plant):
    store = WindowTable()
    _plan(store, "a", "11", "15", T0)
    short = TrafficSettings(horizon_s=1.0)
    with pytest.raises(Blocked) as caught:
        _plan(store, "b", "14", "12", T0, short)
    assert caught.value.vehicle == "a" and "horizon" in caught.value.reason


def test_zone_route_alternatives_are_valid_paths_and_the_earliest_arrival_wins(default_plant):
    store = WindowTable()
    _plan(store, "a", "11", "15", T0)  # holds corridor C1 A1 -> A2
    results = zone_route_paths(default_plant, route_request("14", "12", "roadmap"), 3)
    assert len(results) >= 2 and len({tuple(r.route) for r in results}) == len(results)
    for r in results:
        assert validate_path(r.path, r.checker, step_limit(default_plant.profile(None))) == []
    profile = default_plant.profile(None)
    candidates = [(r.path.poses, path_parts(r.path, profile.speeds)) for r in results]
    best, timed = alternatives(default_grid(), profile, candidates, T0, "b", store.lookup_for("b"), SETTINGS, "b:alt")
    each = [schedule(default_grid(), profile, poses, parts, T0, "b", store.lookup_for("b"), SETTINGS)
            for poses, parts in candidates]
    arrivals = [e.arrive_at for e in each]
    assert best == int(np.argmin(arrivals)) and timed.arrive_at == min(arrivals)


def test_a_vehicle_whose_start_another_plan_drives_through_is_blocked(default_plant):
    store = WindowTable()
    first = _plan(store, "a", "11", "15", T0)
    path, _ = planned("11", "15")
    mid = len(path.poses) // 2
    back = np.ascontiguousarray(path.poses[mid::-1])  # from a pose on a's path (reached after T0) back towards 11
    assert first.t[mid] > T0 + 10
    with pytest.raises(Blocked) as caught:
        schedule(default_grid(), default_plant.profile(None), back, [("hybrid_astar", 0, len(back), 30.0)], T0, "b",
                 store.lookup_for("b"), SETTINGS, "b")
    assert caught.value.vehicle == "a" and "its start" in caught.value.reason


def test_standing_windows_are_open_ended_on_the_pose_cells(default_plant):
    pose = default_plant.stations["20"].pose
    stand = standing_windows(default_grid(), default_plant.profile(None), pose, T0, "p", SETTINGS, "s")
    assert stand and all(w.start == T0 and w.end == float("inf") and w.plan_id == "s" for w in stand)
    assert {w.resource.split("/")[0] for w in stand} == {default_plant.stations["20"].zone}


@pytest.mark.parametrize(("field", "value"), [("cell", 0.0), ("margin_s", -1.0), ("horizon_s", float("nan")),
                                              ("margin_m", "0.1")])
def test_bad_settings_name_the_setting(field, value):
    with pytest.raises(InputError) as caught:
        TrafficSettings(**{field: value})
    assert caught.value.field == f"traffic_{field}" and f"traffic_{field}=" in str(caught.value)


def test_a_part_given_as_a_duration_is_driven_at_one_speed(default_plant):
    path, parts = planned("11", "14")
    t = time_path(path.poses, [p[:3] for p in parts], [p[3].duration for p in parts], 0.0)
    assert t[-1] == pytest.approx(sum(p[3].duration for p in parts)) and np.all(np.diff(t) >= 0)
    with pytest.raises(InputError) as caught:
        time_path(path.poses, [p[:3] for p in parts], [1.0], 0.0)
    assert caught.value.field == "part_durations"


def test_a_one_pose_plan_stands_where_it_is(default_plant):
    store = WindowTable()
    pose = np.array([[*default_plant.stations["20"].pose, 1.0]])
    timed = schedule(default_grid(), default_plant.profile(None), pose, [], T0, "c", store.lookup_for("c"), SETTINGS)
    assert timed.t.tolist() == [T0] and timed.arrive_at == T0 and all(w.end == float("inf") for w in timed.windows)
    store.grant("c", timed.windows, T0)
    with pytest.raises(Blocked) as caught:
        schedule(default_grid(), default_plant.profile(None), pose, [], T0 + 5, "d", store.lookup_for("d"), SETTINGS)
    assert caught.value.vehicle == "c"


def test_warm_up_schedules_on_an_empty_grid():
    from corridor.core.traffic.schedule import warm

    timed = warm()
    cells = {w.resource for w in timed.windows}
    assert timed.arrive_at == pytest.approx(1.0) and "free/0,0" in cells and "free/-2,-2" in cells
