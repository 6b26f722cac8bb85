"""The planners on the small generated plant: Algorithm 1 endpoint pairing, Algorithm 2
waypoints, part continuity, free poses, obstacle-blocked corridors, every path valid; on the
default plant: sampled station pairs (all connected) always give a valid path."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from support.service import default_backend
from support.small_plant import small_plant_file

from corridor.core.errors import InCollisionError, InputError, OutOfMapError, UnknownStationError
from corridor.core.geometry import wrap_angle
from corridor.core.path import validate_path
from corridor.core.planners import plan_route, route_request
from corridor.core.plant import load_plant


@pytest.fixture(scope="module")
def plant(small_plant_path):
    p = load_plant(small_plant_path)
    p.prepare()
    return p


def assert_valid(result, plant) -> None:
    """Continuous, collision-free, within curvature, parts tiling the path with continuous joints."""
    assert result.ok, result.error
    path = result.path
    checker = result.checker
    assert validate_path(path, checker, 0.08, heading_tol=0.08 / 1.6 * 1.05) == []
    assert len(checker.path_collisions(path.poses)) == 0
    assert path.parts[0].start == 0 and path.parts[-1].end == len(path.poses)
    for a, b in zip(path.parts, path.parts[1:], strict=False):
        assert a.end == b.start and b.end > b.start
    steps = np.hypot(*np.diff(path.poses[:, :2], axis=0).T)
    assert steps.max() < 0.08
    dth = np.abs(wrap_angle(np.diff(path.poses[:, 2])))
    assert np.all(dth <= steps / plant.profile().vehicle.min_turning_radius * 1.05 + 1e-9)


def part_poses(result, kind):
    return [result.path.poses[p.start : p.end] for p in result.path.parts if p.kind == kind]


def test_roadmap_pairs_the_corridor_endpoints(plant) -> None:
    r = plan_route(plant, route_request(1, 2, "roadmap"))
    assert_valid(r, plant)
    assert [p.kind for p in r.path.parts] == ["exit", "hybrid_astar", "corridor", "hybrid_astar", "entry"]
    assert r.route in (["A", "C1", "B"], ["A", "C2", "B"])
    chain = plant.chains[(r.route[1], "A", "B")]
    exit_, leg1, corridor, leg2, entry = r.path.parts
    P = r.path.poses
    s1, s2 = plant.station(1), plant.station(2)
    # detachment -> first endpoint, corridor start..end, last endpoint -> attachment
    assert P[leg1.start - 1, :3] == pytest.approx(s1.detachment, abs=1e-6)
    assert P[corridor.start - 1, :3] == pytest.approx(chain.start_pose, abs=1e-6)
    assert P[corridor.end - 1, :3] == pytest.approx(chain.end_pose, abs=1e-6)
    assert P[entry.start - 1, :3] == pytest.approx(s2.attachment, abs=1e-6)
    assert P[-1, :3] == pytest.approx(s2.pose, abs=1e-6)
    assert P[0, :3] == pytest.approx(s1.pose, abs=1e-6)
    # fixed parts are driven as designed: forward in the corridor, reverse into the dock
    assert np.all(P[corridor.start : corridor.end - 1, 3] == 1)
    assert np.all(P[entry.start : -1, 3] == -1) and np.all(P[exit_.start : exit_.end - 1, 3] == 1)
    assert [leg.label for leg in r.legs] == [f"detachment>{chain.corridor}", f"{chain.corridor}>attachment"]


def test_waypoints_at_opening_midpoints_heading_into_the_next_zone(plant) -> None:
    r = plan_route(plant, route_request(1, 2, "waypoint"))
    assert_valid(r, plant)
    c = r.route[1]
    assert r.route == ["A", c, "B"]
    y = {"C1": 4.0, "C2": 10.0}[c]
    assert len(r.waypoints) == 2
    assert r.waypoints[0] == pytest.approx((10.0, y, 0.0))
    assert r.waypoints[1] == pytest.approx((16.0, y, 0.0))
    legs = [p for p in r.path.parts if p.kind == "hybrid_astar"]
    assert len(legs) == 3
    tol = plant.waypoint_heading_tolerance
    for leg, wp in zip(legs[:2], r.waypoints, strict=True):
        end = r.path.poses[leg.end] if leg.end < len(r.path.poses) else r.path.poses[-1]
        end = r.path.poses[leg.end - 1] if np.hypot(*(end[:2] - wp[:2])) > 1e-6 else end
        assert math.hypot(end[0] - wp[0], end[1] - wp[1]) < 1e-6
        assert abs(float(wrap_angle(end[2] - wp[2]))) <= tol + 1e-9
    assert r.path.poses[-1, :3] == pytest.approx(plant.station(2).pose, abs=1e-6)


def test_same_area_waypoint_equals_roadmap(plant) -> None:
    a = plan_route(plant, route_request(2, 3, "roadmap"))
    b = plan_route(plant, route_request(2, 3, "waypoint"))
    assert_valid(a, plant)
    assert a.route == b.route == ["B"]
    assert [p.kind for p in a.path.parts] == ["exit", "hybrid_astar", "entry"]
    assert np.array_equal(a.path.poses, b.path.poses)


def test_hybrid_astar_alone(plant) -> None:
    r = plan_route(plant, route_request(1, 3, "hybrid_astar"))
    assert_valid(r, plant)
    assert [p.kind for p in r.path.parts] == ["hybrid_astar"]
    assert r.path.poses[0, :3] == pytest.approx(plant.station(1).pose)


@pytest.mark.parametrize("algorithm", ["roadmap", "waypoint"])
def test_free_poses_have_no_exit_or_entry(plant, algorithm) -> None:
    r = plan_route(plant, route_request((5.0, 5.0, 0.0), (22.0, 7.0, math.pi), algorithm))
    assert_valid(r, plant)
    kinds = {p.kind for p in r.path.parts}
    assert "exit" not in kinds and "entry" not in kinds
    assert r.route[0] == "A" and r.route[-1] == "B"
    assert r.path.poses[0, :3] == pytest.approx((5.0, 5.0, 0.0))
    assert r.path.poses[-1, :3] == pytest.approx((22.0, 7.0, math.pi))


@pytest.mark.parametrize("algorithm", ["roadmap", "waypoint", "hybrid_astar"])
def test_blocked_corridor_is_avoided(plant, algorithm) -> None:
    free = plan_route(plant, route_request(1, 2, algorithm))
    used = free.route[1] if algorithm != "hybrid_astar" else None
    # block whichever corridor the free plan uses (hybrid_astar: block C1)
    y = {"C1": 4.0, "C2": 10.0}[used or "C1"]
    obstacle = [{"type": "circle", "x": 13.0, "y": y, "radius": 0.3}]
    r = plan_route(plant, route_request(1, 2, algorithm, obstacles=obstacle))
    assert_valid(r, plant)
    assert not r.checker.pose_free(13.0, y, 0.0)  # the checker includes the request obstacle
    other = "C2" if y == 4.0 else "C1"
    if algorithm != "hybrid_astar":
        assert r.route == ["A", other, "B"]
        assert any("blocked" in n or "re-routing" in n for n in r.notes)
    ys = r.path.poses[(r.path.poses[:, 0] > 11) & (r.path.poses[:, 0] < 15), 1]
    assert np.all(np.abs(ys - {"C1": 4.0, "C2": 10.0}[other]) < 1.0)


@pytest.mark.parametrize("algorithm", ["roadmap", "waypoint"])
def test_every_corridor_blocked_gives_no_path(plant, algorithm) -> None:
    obstacles = [
        {"type": "circle", "x": 13.0, "y": 4.0, "radius": 0.3},
        {"type": "polygon", "points": [[12.8, 9.0], [13.2, 9.0], [13.2, 11.0], [12.8, 11.0]]},
    ]
    r = plan_route(plant, route_request(1, 2, algorithm, obstacles=obstacles))
    assert r.status in ("no_path", "timeout") and r.path is None
    assert r.error is not None and r.error.code in ("no_path", "timeout")
    assert "leg" in r.error.message or "cannot be reached" in r.error.message


def test_blocked_chain_replaced_by_hybrid_astar(tmp_path: Path) -> None:
    # one 4 m wide corridor: an obstacle on its centre line blocks the fixed chain, not the vehicle
    p = load_plant(small_plant_file(tmp_path, corridor_width=4.0, corridors=("C1",)))
    ob = [{"type": "circle", "x": 13.0, "y": 4.0, "radius": 0.25}]
    r = plan_route(p, route_request(1, 2, "roadmap", obstacles=ob))
    assert_valid(r, p)
    assert "corridor" not in {q.kind for q in r.path.parts}
    assert any("Hybrid A* replaces C1 A>B" in n for n in r.notes)
    inside = r.path.poses[(r.path.poses[:, 0] > 12.5) & (r.path.poses[:, 0] < 13.5)]
    assert len(inside) and np.all(np.abs(inside[:, 1] - 4.0) > 0.25)


def test_leg_cache_hook_shares_legs(plant) -> None:
    class Cache:
        def __init__(self):
            self.data = {}

        def get(self, key):
            return self.data.get(key)

        def put(self, key, value):
            self.data[key] = value

    cache = Cache()  # the leg cache serves the legs prepared legs do not (prepared_legs=False: all)
    first = plan_route(plant, route_request(1, 2, "roadmap"), leg_cache=cache, prepared_legs=False)
    assert len(cache.data) == 2 and not any(leg.cached for leg in first.legs)
    key = next(iter(cache.data))
    assert plant.version in key and "forklift" in key
    # shares detachment -> corridor
    second = plan_route(plant, route_request(1, 3, "roadmap"), leg_cache=cache, prepared_legs=False)
    assert second.legs[0].cached and not second.legs[-1].cached
    assert_valid(second, plant)
    blocked = plan_route(
        plant, route_request(1, 2, "roadmap", obstacles=[(20.0, 12.5, 0.2)]), leg_cache=cache, prepared_legs=False
    )
    assert not any(leg.cached for leg in blocked.legs)  # the obstacle digest is part of the key


def test_bad_input_raises_clear_errors(plant) -> None:
    with pytest.raises(UnknownStationError, match="known: 1, 2, 3"):
        plan_route(plant, route_request(1, 99))
    with pytest.raises(OutOfMapError):
        plan_route(plant, route_request((-5.0, 1.0, 0.0), 2))
    with pytest.raises(InCollisionError):
        plan_route(plant, route_request((13.0, 7.0, 0.0), 2))
    with pytest.raises(InputError, match="must be one of"):
        plan_route(plant, route_request(1, 2, "dijkstra"))
    with pytest.raises(InputError):
        plan_route(plant, route_request(1, 2, obstacles=[{"type": "circle", "x": 1, "y": 2, "radius": -1}]))
    with pytest.raises(InCollisionError):  # the goal dock covered by a request obstacle
        plan_route(plant, route_request(1, 2, obstacles=[{"type": "circle", "x": 23.0, "y": 10.8, "radius": 0.3}]))


def test_unvalidated_plant_with_a_colliding_segment_never_returns_it(tmp_path: Path) -> None:
    def mutate(p: dict) -> None:
        p["segments"] = [s for s in p["segments"] if s["id"] != "C1:A>B"]  # A>B only through C2
        seg = next(s for s in p["segments"] if s["id"] == "C2:A>B")
        seg["control_points"] = [[8.5, 10.0], [12.0, 10.0], [14.0, 10.6], [17.5, 10.6]]
        next(n for n in p["nodes"] if n["id"] == seg["to_node"]).update(y=10.6)

    p = load_plant(small_plant_file(tmp_path, mutate), validate=False)
    assert any("C2:A>B: swept footprint" in e for e in p.problems)
    r = plan_route(p, route_request(1, 2, "roadmap"))
    assert r.status == "no_path" and r.path is None
    assert "collision" in r.error.message


def test_concurrent_threads_plan_the_same_paths(plant) -> None:
    from concurrent.futures import ThreadPoolExecutor

    queries = [(1, 2, "roadmap"), (2, 1, "waypoint"), (3, 1, "hybrid_astar"), (2, 3, "roadmap")] * 2
    sequential = [plan_route(plant, route_request(a, b, alg)).path.poses for a, b, alg in queries]
    with ThreadPoolExecutor(max_workers=2) as pool:
        parallel = list(pool.map(lambda q: plan_route(plant, route_request(*q)).path.poses, queries))
    for s, p in zip(sequential, parallel, strict=True):
        assert np.array_equal(s, p)


# -- the default plant: every station pair is connected (docs/benchmarks.md: 182/182 with each
# algorithm), so a sampled pair must always give a valid path ------------------------------------

DEFAULT_STATIONS = [str(i) for i in range(11, 25)]  # maps/default_plant.yaml


def test_default_station_list_is_the_plant_s(default_plant) -> None:
    assert sorted(str(s) for s in default_plant.stations) == sorted(DEFAULT_STATIONS)


@settings(max_examples=25, deadline=None)
@given(
    pair=st.lists(st.sampled_from(DEFAULT_STATIONS), min_size=2, max_size=2, unique=True),
    algorithm=st.sampled_from(["roadmap", "waypoint", "hybrid_astar"]),
)
def test_sampled_default_station_pairs_are_always_connected(pair, algorithm) -> None:
    default_plant = default_backend().plant  # (not a fixture argument: hypothesis would print the plant)
    start, goal = pair
    result = plan_route(default_plant, route_request(start, goal, algorithm))
    assert result.ok, f"{algorithm} {start} -> {goal}: {result.status}: {result.error}"
    poses = result.path.poses
    assert validate_path(result.path, result.checker, 0.08) == []
    for pose, station in ((poses[0], default_plant.station(start)), (poses[-1], default_plant.station(goal))):
        assert pose[:2] == pytest.approx(station.pose[:2], abs=1e-6)
        assert abs(wrap_angle(pose[2] - station.pose[2])) < 1e-3  # the file's headings have 4 decimals
