"""The traffic scheduler (corridor.core.traffic.schedule) on the default plant: waits make plans'
cell windows disjoint, an independent space-time check (tests/support/spacetime.py, exact
footprints every 0.05 s) finds no overlap where unscheduled plans overlap, Blocked names the holder."""

from __future__ import annotations

import numpy as np
import pytest
from support.spacetime import TimedTrack, overlaps
from support.traffic_scenario import SEVEN, WindowDict, default_grid, planned

from corridor.core.traffic.schedule import (
    Blocked,
    TimedPlan,
    TrafficSettings,
    alternatives,
    schedule,
    standing_windows,
    time_path,
)
from corridor.core.traffic.timeline import wait_points

T0 = 1_800_000_000.0
SETTINGS = TrafficSettings()


def _plan(store: WindowDict, vehicle: str, start: str, goal: str, depart_at: float,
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


def _stand_at_starts(store: WindowDict, missions, since: float) -> None:
    from support.service import default_backend

    plant = default_backend().plant
    for vehicle, (start, _goal) in missions.items():
        store.grant(vehicle, standing_windows(default_grid(), plant.profile(None), plant.stations[start].pose, since,
                                              vehicle, SETTINGS), since)


def test_head_on_in_one_corridor_waits_until_the_corridor_is_free(default_plant):
    missions = {"a": ("11", "15"), "b": ("14", "12")}  # A1 -> A2 and A2 -> A1: corridor C1 both ways
    store = WindowDict()
    _stand_at_starts(store, missions, T0 - 5)
    timed = {v: _plan(store, v, s, g, T0) for v, (s, g) in missions.items()}
    for v, (s, g) in missions.items():
        _assert_timed(s, g, timed[v], T0)
    assert not timed["a"].waits and timed["b"].waits and sum(w.duration for w in timed["b"].waits) > 1.0
    assert store.clashes() == []
    polygon = default_plant.profile(None).vehicle.footprint
    tracks = {v: [_track(s, g, timed[v])] for v, (s, g) in missions.items()}
    assert overlaps(tracks, polygon) == []
    plain = {v: [_plain(s, g, T0)] for v, (s, g) in missions.items()}
    assert overlaps(plain, polygon), "unscheduled head-on plans should overlap (else this test cannot fail)"


def test_seven_vehicles_there_and_on_again_never_overlap(default_plant):
    missions = {f"v{i}": pair for i, pair in enumerate(SEVEN)}
    store = WindowDict()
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
    assert store.clashes() == []
    polygon = default_plant.profile(None).vehicle.footprint
    assert overlaps(tracks, polygon, step=0.05) == []
    assert overlaps(plain, polygon, step=0.05), "the plain plans should overlap (else this test cannot fail)"


def test_a_goal_held_open_ended_is_blocked_naming_the_holder(default_plant):
    store = WindowDict()
    _stand_at_starts(store, {"parked": ("20", "20")}, T0 - 5)
    with pytest.raises(Blocked) as caught:
        _plan(store, "mover", "11", "20", T0)
    held = {w.resource for rows in store.by_resource.values() for w in rows}
    assert caught.value.vehicle == "parked" and caught.value.resource in held
    assert caught.value.resource.split("/")[0] == default_plant.stations["20"].zone
    assert "parked" in str(caught.value) and "open-ended" in caught.value.reason


def test_no_schedule_within_the_horizon_is_blocked(default_plant):
    store = WindowDict()
    _plan(store, "a", "11", "15", T0)
    short = TrafficSettings(horizon_s=1.0)
    with pytest.raises(Blocked) as caught:
        _plan(store, "b", "14", "12", T0, short)
    assert caught.value.vehicle == "a" and "horizon" in caught.value.reason


def test_alternatives_take_the_earliest_arrival(default_plant):
    store = WindowDict()
    _plan(store, "a", "11", "15", T0)
    profile = default_plant.profile(None)
    slow, slow_parts = planned("14", "12")
    fast, fast_parts = planned("14", "17")  # another goal stands in for another route here
    best, timed = alternatives(default_grid(), profile, [(slow.poses, slow_parts), (fast.poses, fast_parts)], T0,
                               "b", store.lookup_for("b"), SETTINGS, "b:alt")
    each = [schedule(default_grid(), profile, p.poses, parts, T0, "b", store.lookup_for("b"), SETTINGS)
            for p, parts in ((slow, slow_parts), (fast, fast_parts))]
    assert best == int(np.argmin([e.arrive_at for e in each])) and timed.arrive_at == min(e.arrive_at for e in each)
