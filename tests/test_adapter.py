"""The wire -> core seam: one decoded PlanRequest becomes one RouteRequest (service adapter), with
the same error codes and field names for bad input; the wire constants and the core's agree."""

from __future__ import annotations

import time

import pytest
from support.service import default_backend

from corridor.core.planners import plan_route
from corridor.core.request import ALGORITHMS as CORE_ALGORITHMS
from corridor.core.request import Algorithm, Obstacles, RouteRequest, route_request, station_id
from corridor.schemas import keys
from corridor.schemas.wire import ALGORITHMS, PlanRequest, Pose
from corridor.schemas.wire import Algorithm as WireAlgorithm
from corridor.service.adapter import route_request as adapt
from corridor.service.cache import plan_key
from corridor.service.codec import ServiceError, decode_plan_request, request_from_parameters
from corridor.service.replies import reply_from_route, summary_reply
from corridor.service.settings import ServiceSettings

SETTINGS = ServiceSettings(max_obstacles=4, max_polygon_points=8, max_timeout=30.0, default_timeout=5.0)


def _route(payload: bytes, arrived: float = 100.0) -> RouteRequest:
    return adapt(decode_plan_request(payload, "json"), default_backend(), SETTINGS, arrived)


def test_one_wire_request_becomes_one_route_request():
    route = _route(
        b'{"start": 13, "goal": {"kind": "pose", "x": 40, "y": 25.5, "theta": 1.5}, "algorithm": "waypoint",'
        b' "obstacles": [{"type": "circle", "x": 1, "y": 2, "radius": 0.5},'
        b' {"type": "polygon", "points": [[0, 0], [1, 0], [1, 1]]}], "timeout": 2.5}'
    )
    assert route == RouteRequest(
        start="13",
        goal=(40.0, 25.5, 1.5),
        algorithm=Algorithm.WAYPOINT,
        vehicle=default_backend().plant.default_vehicle,
        obstacles=Obstacles(((1.0, 2.0, 0.5),), (((0.0, 0.0), (1.0, 0.0), (1.0, 1.0)),)),
        deadline=102.5,
    )
    assert isinstance(route.start, str) and all(isinstance(v, float) for v in route.goal)


def test_every_spelling_of_a_station_is_one_route_and_one_cache_key():
    forms = [
        b'{"start": 13, "goal": 19}',
        b'{"start": "13", "goal": " 19 "}',
        b'{"start": {"kind": "station", "id": "013"}, "goal": {"kind": "station", "id": 19}}',
    ]
    routes = [_route(data) for data in forms]
    routes.append(adapt(request_from_parameters("start=13;goal=19"), default_backend(), SETTINGS, 100.0))
    assert len(set(routes)) == 1
    assert routes[0].start == "13" and routes[0].goal == "19" and routes[0].deadline == 105.0  # default timeout
    assert len({plan_key(default_backend(), r) for r in routes}) == 1
    # the core's own builder (CLI, benchmarks) gives the same canonical request
    assert route_request(13, "19", vehicle=routes[0].vehicle, deadline=105.0) == routes[0]


@pytest.mark.parametrize(
    ("payload", "code", "field", "message"),
    [
        (b'{"start": 999, "goal": 19}', "unknown_station", "start", "start=999: unknown station; known: "),
        (b'{"start": "999", "goal": 19}', "unknown_station", "start", "start=999: unknown station; known: "),
        (b'{"start": 13, "goal": "nope"}', "unknown_station", "goal", "goal='nope': unknown station; known: "),
        (b'{"start": "--13", "goal": 19}', "unknown_station", "start", "start='--13'"),
        ('{"start": "\u00b2", "goal": 19}'.encode(), "unknown_station", "start", "unknown station"),
        (b'{"start": 13, "goal": 19, "profile": "truck"}', "unknown_vehicle", "profile", "profile='truck'"),
        (b'{"start": "  ", "goal": 19}', "bad_request", "start", "empty station id"),
        (b'{"start": {"kind": "pose", "x": 1, "y": 2, "theta": NaN}, "goal": 19}', None, None, None),
        (b'{"start": 13, "goal": {"kind": "pose", "x": 1e999, "y": 2}}', "bad_request", "goal.x", "out of range"),
        (b'{"start": 13, "goal": 19, "obstacles": [{"type": "circle", "x": 1, "y": 2, "radius": 0}]}',
         "bad_request", "obstacles[0].radius", "must be > 0"),
        (b'{"start": 13, "goal": 19, "timeout": 31}', "bad_request", "timeout", "max_timeout=30.0"),
    ],
)
def test_bad_ids_and_poses_keep_their_codes_and_fields(payload, code, field, message):
    if code is None:  # NaN is not JSON: the decoder names the payload
        with pytest.raises(ServiceError) as info:
            decode_plan_request(payload, "json")
        assert info.value.code == "bad_request"
        return
    with pytest.raises(ServiceError) as info:
        _route(payload)
    assert (info.value.code, info.value.field) == (code, field)
    assert message in info.value.message


@pytest.mark.parametrize("axis", ["x", "y", "theta"])
def test_a_pose_that_is_not_finite_is_a_bad_request_naming_the_axis(axis):
    values = {"x": 1.0, "y": 2.0, "theta": 0.0, axis: float("inf")}
    request = PlanRequest(start=13, goal=Pose(**values))
    with pytest.raises(ServiceError) as info:
        adapt(request, default_backend(), SETTINGS, 0.0)
    assert (info.value.code, info.value.field) == ("bad_request", f"goal.{axis}")
    assert "must be a finite number" in info.value.message


def test_the_adapter_checks_the_vehicle_before_the_stations():
    with pytest.raises(ServiceError) as info:
        _route(b'{"start": 999, "goal": 19, "profile": "truck"}')
    assert info.value.code == "unknown_vehicle"


def test_canonical_station_ids():
    assert {station_id(v) for v in (13, "13", " 13", "013", "0013 ")} == {"13"}
    assert station_id("-0") == "0" and station_id(-4) == "-4" and station_id(" dock A ") == "dock A"
    assert station_id("1" * 5000) == "1" * 5000  # no int() round trip, no digit limit


def test_one_obstacle_key_and_digest():
    a = route_request(13, 19, obstacles=[(1, 2, 0.5), {"type": "polygon", "points": [[0, 0], [1, 0], [1, 1]]}])
    b = route_request(13, 19, obstacles=[{"type": "circle", "x": 1.0, "y": 2.0, "radius": 0.5},
                                         [(0, 0), (1, 0), (1, 1)]])
    assert a.obstacles == b.obstacles and a.obstacles.key == b.obstacles.key
    assert a.obstacles.digest == b.obstacles.digest and len(a.obstacles.digest) == 16
    moved = route_request(13, 19, obstacles=[(1, 2.001, 0.5)])
    assert moved.obstacles.digest != a.obstacles.digest
    assert route_request(13, 19).obstacles.digest == "" and not route_request(13, 19).obstacles


def test_core_and_wire_agree_on_the_algorithms():
    assert CORE_ALGORITHMS == ALGORITHMS == WireAlgorithm.__args__
    assert [a.value for a in Algorithm] == list(ALGORITHMS)
    assert summary_reply(default_backend().plant).algorithms == list(ALGORITHMS)


def test_key_expressions_are_built_in_one_place():
    assert keys.key_expressions("p", "i") == {
        "plan": "corridor/p/plan",
        "stations": "corridor/p/stations",
        "plant": "corridor/p/plant",
        "health": "corridor/p/health",
        "telemetry": "corridor/p/telemetry",
        "records": "corridor/p/telemetry/requests",
        "liveliness": "corridor/p/service/i",
        "plan_direct": "corridor/p/instance/i/plan",
        "state": "corridor/p/state",
        "state_applied": "corridor/p/state/applied/i",
        "cache": "corridor/p/cache/i",
        "reservations": "corridor/p/reservations",
        "traffic_cancel": "corridor/p/traffic/cancel",
        "traffic_progress": "corridor/p/traffic/progress/*",
        "traffic_notice": "corridor/p/traffic/notice/<vehicle>",
    }
    assert keys.liveliness_key("p", "*") == "corridor/p/service/*"
    assert (keys.encoding_of("json"), keys.encoding_of("msgpack")) == ("application/json", "application/msgpack")


def test_a_route_request_from_the_adapter_plans_in_the_core():
    backend = default_backend()
    route = _route(b'{"start": 13, "goal": 19}', arrived=time.perf_counter())
    result = plan_route(backend.plant, route)
    assert result.ok and result.path is not None
    assert result.vehicle == route.vehicle and result.algorithm is Algorithm.ROADMAP
    reply = reply_from_route(backend.plan(route, None), backend.plant)
    assert reply.status == "ok" and reply.path[0].x == pytest.approx(float(result.path.poses[0, 0]))
