"""A reply's metrics and parts built where they are cheap (``service.reply_parts``: fixed parts'
clearance and measures once per plant, legs' clearance bounded, the path's measures combined from
its parts and joints, ``service.path_measures``) equal the full computation on both shipped
plants, for station pairs and pose requests (cusps, max curvature and clearance exactly; length
and heading change, sums in another order, to ``REL_TOL``); the bounded clearance kernel equals
the full sweep; the service names its phases so that they add up to ``total_ms``."""

from __future__ import annotations

import math
import random
from pathlib import Path

import msgspec
import numpy as np
import pytest
from support.service import running_service

from corridor.clients.client import make_config
from corridor.core.collision import CollisionChecker, outline_clearance
from corridor.core.grid_map import GridMap
from corridor.core.path import path_metrics
from corridor.core.planners import plan_route
from corridor.core.plant import Plant, load_plant
from corridor.core.request import route_request
from corridor.core.vehicle import Vehicle
from corridor.schemas.wire import PlanReply
from corridor.service.lane_widths import plant_segment_widths
from corridor.service.outcome import SERVICE_PHASES
from corridor.service.replies import reply_from_route, wire_part
from corridor.tools.bench_uncached import free_area_poses

WAREHOUSE = Path(__file__).resolve().parents[1] / "maps" / "warehouse_plant.yaml"
#: How far a combined sum (length, heading change) may be from the whole path's, relative.
REL_TOL = 1e-9


@pytest.fixture(scope="module")
def warehouse() -> Plant:
    return load_plant(WAREHOUSE)


def _full_clearance(checker: CollisionChecker, poses: np.ndarray) -> float:
    """Every pose's outline sampled (the definition of the clearance)."""
    local = checker._local(poses)
    return max(float(outline_clearance(local, checker.outline, checker.distance, checker.grid.resolution)), 0.0)


def _queries(plant: Plant, count: int, seed: int) -> list[tuple]:
    ids = list(plant.stations)
    pairs = [(a, b) for a in ids for b in ids if a != b]
    rng = random.Random(seed)
    chosen = rng.sample(pairs, count)
    poses = [(p, rng.choice(ids)) for p in free_area_poses(plant, count, seed)]
    return chosen + poses


def _assert_measures_equal(metrics, full) -> None:
    assert metrics.cusps == full.cusps and metrics.max_curvature == full.max_curvature
    assert metrics.length == pytest.approx(full.length, rel=REL_TOL, abs=1e-12)
    assert metrics.heading_change == pytest.approx(full.heading_change, rel=REL_TOL, abs=1e-12)


@pytest.mark.parametrize("which", ["default", "warehouse"])
def test_combined_measures_equal_the_whole_paths_on_many_requests(which, default_plant, warehouse) -> None:
    """Roadmap station pairs (fixed parts and prepared legs from the memo) and pose requests
    (a searched free leg), each reply's measures twice (the second from the memo) against
    ``path_metrics`` of the whole path; a reply without columns is the same reply apart from
    its ``path``."""
    plant = default_plant if which == "default" else warehouse
    checked = 0
    for start, goal in _queries(plant, 30, 23)[:45]:
        result = plan_route(plant, route_request(start, goal, "roadmap"))
        if not result.ok:
            continue
        full = path_metrics(result.path.poses, None)
        for _ in range(2):
            reply = reply_from_route(result, plant)
            _assert_measures_equal(reply.metrics, full)
        bare = reply_from_route(result, plant, columns=False)
        assert len(bare.path) == 0 and msgspec.structs.replace(bare, path=reply.path) == reply
        checked += 1
    assert checked >= 40


@pytest.mark.parametrize("which", ["default", "warehouse"])
def test_reply_metrics_and_parts_equal_the_full_computation(which, default_plant, warehouse) -> None:
    plant = default_plant if which == "default" else warehouse
    checked = 0
    for algorithm in ("roadmap", "waypoint", "hybrid_astar"):
        for start, goal in _queries(plant, 5, 11):
            for _ in range(2):  # the second reply of a plan takes its fixed parts from the memo
                result = plan_route(plant, route_request(start, goal, algorithm))
                if not result.ok:
                    continue
                poses = result.path.poses
                reply = reply_from_route(result, plant)
                full = path_metrics(poses, None)
                speeds = plant.profile(result.vehicle).speeds
                assert reply.metrics.min_clearance == _full_clearance(result.checker, poses)
                _assert_measures_equal(reply.metrics, full)
                checker = result.checker

                def widths(segment: str, result=result, checker=checker):
                    if segment not in plant.segments or checker is None:
                        return None
                    return plant_segment_widths(plant, result.vehicle, segment, checker)

                assert reply.parts == [wire_part(p, poses, speeds, None, widths) for p in result.path.parts]
                checked += 1
    assert checked >= 40


def test_fixed_part_clearance_with_request_obstacles_is_the_requests(default_plant) -> None:
    """An obstacle on a corridor changes the clearance: the memo (profile checker) is not used."""
    plain = plan_route(default_plant, route_request("13", "19", "roadmap"))
    assert plain.ok
    x, y = plain.path.poses[len(plain.path.poses) // 2, :2]
    blocked = plan_route(default_plant, route_request("13", "19", "roadmap", obstacles=[(x + 1.4, y, 0.2)]))
    if not blocked.ok:
        pytest.skip("the obstacle blocks the route")
    reply = reply_from_route(blocked, default_plant)
    assert reply.metrics.min_clearance == _full_clearance(blocked.checker, blocked.path.poses)


def test_bounded_clearance_kernel_equals_the_full_sweep() -> None:
    rng = np.random.default_rng(5)
    occupied = (rng.random((60, 80)) < 0.04).astype(np.uint8)
    occupied[20:30, 30:34] = 1
    grid = GridMap(occupied, 0.05, origin_x=-1.0, origin_y=2.0)
    vehicle = Vehicle.rectangle(0.6, 0.4, 0.15, 0.5, padding=0.02)
    checker = CollisionChecker(grid, vehicle)
    for n in (1, 2, 7, 50, 300):
        poses = np.column_stack((
            rng.uniform(-1.2, 3.2, n), rng.uniform(1.8, 5.2, n), rng.uniform(-math.pi, math.pi, n), np.ones(n)
        ))  # some outlines leave the grid: clearance 0
        full = _full_clearance(checker, poses)
        assert checker.clearance(poses) == full
        for bound in (0.0, 0.03, full, 10.0):
            assert checker.clearance(poses, bound) == min(full, bound)
    inside = np.column_stack((rng.uniform(-0.4, 2.6, 200), rng.uniform(2.6, 4.4, 200), rng.uniform(-3, 3, 200)))
    assert checker.clearance(inside) == _full_clearance(checker, inside)


@pytest.mark.service
def test_service_phases_add_up_to_total_ms() -> None:
    """Uncached plans over real Zenoh: decode, queue, the planner's total and the service's named
    phases account for ``total_ms`` (within 0.5 ms: the edges of a few calls)."""
    import zenoh

    with running_service() as (_svc, endpoint):
        session = zenoh.open(make_config(connect=endpoint, mode="client", multicast_scouting=False))
        try:
            for algorithm in ("roadmap", "hybrid_astar", "roadmap"):
                payload = msgspec.msgpack.encode({"start": 13, "goal": 19, "algorithm": algorithm, "use_cache": False})
                data = next(iter(session.get("corridor/default/plan", payload=payload, timeout=60))).ok.payload
                reply = msgspec.msgpack.decode(data.to_bytes(), type=PlanReply)
                assert reply.status == "ok", reply.error
                t = reply.timing
                assert set(SERVICE_PHASES) <= set(t.phases)
                named = t.decode_ms + t.queue_ms + t.phases["total"] + sum(t.phases[n] for n in SERVICE_PHASES)
                assert named <= t.total_ms + 1e-6
                assert t.total_ms - named < 0.5, t
        finally:
            session.close()


@pytest.mark.service
def test_uncached_replies_carry_pose_columns_only_when_asked() -> None:
    """A reply built without columns (uncached, no poses asked) sends the same parts and metrics;
    an uncached request asking for poses, and a cached plan's later hit asking for them, get
    every pose."""
    import zenoh

    def plan(session, **fields) -> PlanReply:
        payload = msgspec.msgpack.encode({"start": 13, "goal": 19, "algorithm": "roadmap", **fields})
        data = next(iter(session.get("corridor/default/plan", payload=payload, timeout=60))).ok.payload
        reply = msgspec.msgpack.decode(data.to_bytes(), type=PlanReply)
        assert reply.status == "ok", reply.error
        return reply

    with running_service() as (_svc, endpoint):
        session = zenoh.open(make_config(connect=endpoint, mode="client", multicast_scouting=False))
        try:
            bare = plan(session, use_cache=False)
            sampled = plan(session, use_cache=False, poses="sampled")
            cached = plan(session, use_cache=True)
            hit = plan(session, use_cache=True, poses="sampled")
        finally:
            session.close()
    assert len(bare.path) == 0 and len(cached.path) == 0
    assert len(sampled.path) > 100 and hit.cache_hit and hit.path == sampled.path
    assert bare.metrics == sampled.metrics == hit.metrics
    assert [(p.label, p.length, p.geometry) for p in bare.parts] == [(p.label, p.length, p.geometry)
                                                                      for p in sampled.parts]


def test_combined_measures_of_any_partition_equal_path_metrics() -> None:
    """Random poses with gear changes, cut into parts of every size (empty, one pose, many):
    the combined measures are the whole path's."""
    from corridor.core.path import PathPart as CorePart
    from corridor.service.path_measures import combined_measures, piece_measures

    rng = np.random.default_rng(7)
    for n in (2, 3, 5, 40, 301):
        poses = np.column_stack((np.cumsum(rng.uniform(0.0, 0.1, n)), rng.uniform(-1, 1, n),
                                 rng.uniform(-4, 4, n), rng.choice([-1.0, 1.0], n)))
        poses[rng.random(n) < 0.1, :3] = poses[0, :3]  # a few turns on the spot and repeated rows
        for _ in range(5):
            cuts = sorted(rng.integers(0, n + 1, rng.integers(0, 6)).tolist())
            bounds = [0, *cuts, n]
            parts = [CorePart("hybrid_astar", a, b) for a, b in zip(bounds, bounds[1:], strict=False)]
            own = [piece_measures(poses, p.start, p.end) for p in parts]
            got, full = combined_measures(poses, parts, own), path_metrics(poses, None)
            _assert_measures_equal(got, full)


def test_a_kept_path_comes_back_from_the_path_memo_only_with_its_own_rows() -> None:
    """A roadmap station pair of a prepared plant (fixed pieces and prepared legs) is kept whole:
    its second reply takes the kept parts, metrics and duration, equal to the first and to the
    whole path's measures; the same parts with a joint row moved are measured anew."""
    from corridor.core.leg_preparation import prepare_legs
    from corridor.core.path import Path as CorePath
    from corridor.core.plant import default_plant_path
    from corridor.service.reply_parts import KeptParts, reply_parts

    plant = load_plant(default_plant_path())
    ids = list(plant.stations)
    pairs = [(ids[0], ids[3]), (ids[5], ids[1])]
    prepare_legs(plant, pairs=pairs)
    for start, goal in pairs:
        result = plan_route(plant, route_request(start, goal, "roadmap"))
        assert result.ok and any(leg.prepared for leg in result.legs)
        first, second = reply_from_route(result, plant), reply_from_route(result, plant)
        assert isinstance(second.parts, KeptParts) and second.parts is first.parts and second == first
        poses = result.path.poses
        _assert_measures_equal(second.metrics, path_metrics(poses, None))
        assert second.metrics.min_clearance == _full_clearance(result.checker, poses)
        moved = poses.copy()
        joint = result.path.parts[1].start - 1  # the last row of the first part, a joint the measures read
        moved[joint, :2] += 0.05
        profile = plant.profile(result.vehicle)
        prepared = {leg.label for leg in result.legs if leg.prepared}
        speeds = profile.speeds
        anew = reply_parts(CorePath(moved, result.path.parts).parts, moved, plant, profile, result.checker,
                           lambda part, rows, speeds=speeds: wire_part(part, rows, speeds), prepared)
        assert anew.wires is not second.parts
        _assert_measures_equal(anew.measures, path_metrics(moved, None))
