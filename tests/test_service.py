"""The planning service over real Zenoh sessions on loopback, with the real default plant and
planners: formats, cache hits, single-flight, every error code, limits, telemetry, records,
liveliness, drain and plant reload."""

from __future__ import annotations

import asyncio
import math
import shutil
import threading
import time
from pathlib import Path

import msgspec
import pytest
from support.service import client_for, default_backend, running_service, service_threads

from corridor.clients.client import AsyncPlannerClient, with_sampled_poses
from corridor.schemas.wire import (
    HealthReply,
    PlanReply,
    PlanRequest,
    PolygonObstacle,
    RequestRecord,
    StationsReply,
)
from corridor.service.plant_backend import load_backend

pytestmark = pytest.mark.service


@pytest.fixture(scope="module")
def service():
    with running_service() as (svc, endpoint):
        yield svc, endpoint
    assert service_threads() == []


@pytest.fixture(scope="module")
def client(service):
    _, endpoint = service
    c = client_for(endpoint)
    yield c
    c.close()


@pytest.fixture(scope="module")
def stations(client):
    reply = client.stations()
    assert reply.status == "ok"
    return {s.id: s for s in reply.stations}


def _raw_get(client, selector: str, payload: bytes | None, encoding: str | None):
    replies = list(client.session.get(selector, payload=payload, encoding=encoding, timeout=20))
    assert len(replies) == 1
    sample = replies[0].ok
    assert sample is not None
    return sample


def _assert_route(reply: PlanReply, stations, start: str, goal: str) -> None:
    assert reply.status == "ok", reply.error
    if len(reply.path) == 0:  # a wire request without ``poses``: geometry only, sampled here
        reply = with_sampled_poses(reply)
    first, last = reply.path[0], reply.path[-1]
    for pose, station in ((first, stations[start]), (last, stations[goal])):
        assert math.hypot(pose.x - station.x, pose.y - station.y) < 0.05
    assert reply.parts[0].start == 0 and reply.parts[-1].end == len(reply.path)
    for a, b in zip(reply.parts, reply.parts[1:], strict=False):
        assert a.end == b.start
    for a, b in zip(reply.path, reply.path[1:], strict=False):
        assert math.hypot(b.x - a.x, b.y - a.y) < 0.2  # one continuous path
    assert reply.plant == "default" and reply.plant_version == default_backend().version


@pytest.mark.parametrize(
    ("payload", "encoding", "expected"),
    [
        (msgspec.msgpack.encode({"start": 13, "goal": 19}), "application/msgpack", "msgpack"),
        (msgspec.msgpack.encode({"start": 13, "goal": 19}), None, "msgpack"),
        (b'{"start": 13, "goal": 19}', None, "json"),  # what the zenoh CLI sends
        (b'{"start": "13", "goal": "19"}', "application/json", "json"),
    ],
)
def test_plan_reply_comes_in_the_request_format(client, stations, payload, encoding, expected):
    sample = _raw_get(client, "corridor/default/plan", payload, encoding)
    data = sample.payload.to_bytes()
    if expected == "json":
        assert "json" in str(sample.encoding)
        reply = msgspec.json.decode(data, type=PlanReply)
    else:
        assert str(sample.encoding) == "application/msgpack"
        reply = msgspec.msgpack.decode(data, type=PlanReply)
    _assert_route(reply, stations, "13", "19")
    assert reply.algorithm == "roadmap"
    assert reply.timing.total_ms > 0 and reply.timing.decode_ms > 0


def test_selector_parameters_without_payload(client, stations):
    sample = _raw_get(client, "corridor/default/plan?start=13;goal=19;algorithm=waypoint;format=json", None, None)
    assert "json" in str(sample.encoding)
    reply = msgspec.json.decode(sample.payload.to_bytes(), type=PlanReply)
    _assert_route(reply, stations, "13", "19")
    assert reply.algorithm == "waypoint"


def test_cache_hits_for_any_spelling_of_the_same_request(client, stations):
    first = client.plan(14, 20)
    _assert_route(first, stations, "14", "20")
    again = client.plan("14", {"kind": "station", "id": "20"}, request_id="r-2")
    assert again.cache_hit and not first.cache_hit
    assert again.request_id == "r-2"
    assert again.path == first.path and again.parts == first.parts and again.metrics == first.metrics
    assert again.timing.legs == [] and again.timing.total_ms < first.timing.total_ms
    fresh = client.plan(14, 20, use_cache=False)
    assert not fresh.cache_hit and fresh.status == "ok" and fresh.path == first.path
    other_algorithm = client.plan(14, 20, algorithm="waypoint")
    assert not other_algorithm.cache_hit


def test_identical_concurrent_requests_compute_once(service, client, stations):
    svc, _ = service
    telemetry = svc.endpoints["default"].telemetry
    before = telemetry.summary()
    replies: list[PlanReply] = []
    lock = threading.Lock()
    barrier = threading.Barrier(6)

    def ask() -> None:
        barrier.wait()
        reply = client.plan(15, 18, algorithm="hybrid_astar")
        with lock:
            replies.append(reply)

    threads = [threading.Thread(target=ask) for _ in range(6)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(60)
    assert len(replies) == 6
    assert all(r.status == "ok" for r in replies), [r.error for r in replies]
    computed = [r for r in replies if not r.cache_hit]
    assert len(computed) == 1
    assert all(r.path == computed[0].path for r in replies)
    after = telemetry.summary()
    assert after.misses - before.misses == 1
    assert after.hits - before.hits == 5
    assert after.shared - before.shared == sum(r.shared for r in replies)


def _box_around(x: float, y: float) -> list[PolygonObstacle]:
    """Four walls around a docked vehicle (1.0 m x 1.8 m footprint heading +y) that leave it free
    but unable to move anywhere."""

    def rect(x0: float, y0: float, x1: float, y1: float) -> PolygonObstacle:
        return PolygonObstacle(points=[(x0, y0), (x1, y0), (x1, y1), (x0, y1)])

    return [
        rect(x - 1.1, y - 1.6, x - 0.8, y + 2.8),
        rect(x + 0.8, y - 1.6, x + 1.1, y + 2.8),
        rect(x - 1.1, y + 2.5, x + 1.1, y + 2.8),
        rect(x - 1.1, y - 1.6, x + 1.1, y - 1.3),
    ]


def test_every_planning_error_is_a_reply_naming_the_field(client, stations):
    grid = default_backend().plant.grid
    row, col = grid.cell_of(26.0, 5.0)
    assert grid.occupied[row, col] == 1, "the default plant changed: pick another wall pose"
    s13 = stations["13"]
    cases = [
        ({"start": 999, "goal": 19}, "unknown_station", "start"),
        ({"start": 13, "goal": "nope"}, "unknown_station", "goal"),
        ({"start": 13, "goal": 19, "profile": "truck"}, "unknown_vehicle", "profile"),
        ({"start": (-50.0, -50.0, 0.0), "goal": 19}, "out_of_map", "start"),
        ({"start": 13, "goal": (26.0, 5.0, 0.0)}, "in_collision", "goal"),
        ({"start": 13, "goal": 19, "obstacles": _box_around(s13.x, s13.y)}, "no_path", None),
        (
            {"start": 13, "goal": 19, "algorithm": "hybrid_astar", "timeout": 0.002, "use_cache": False},
            "timeout",
            None,
        ),
        ({"start": 13, "goal": 19, "timeout": 1000.0}, "bad_request", "timeout"),
        (
            {"start": 13, "goal": 19, "obstacles": [{"type": "circle", "x": 1, "y": 1, "radius": 1}] * 65},
            "bad_request",
            "obstacles",
        ),
    ]
    for request, code, field in cases:
        start, goal = request.pop("start"), request.pop("goal")
        reply = client.plan(start, goal, **request)
        assert reply.status == "error", (request, reply)
        assert reply.error.code == code, (request, reply.error)
        assert reply.path == [] and reply.error.message
        if field is not None:
            assert reply.error.field == field, reply.error
        if code == "bad_request":
            assert "max_" in reply.error.message  # names the limit
    # the service is still fine afterwards
    assert client.plan(13, 19).status == "ok"


@pytest.mark.parametrize(
    ("payload", "field"),
    [
        (b'{"start": 13}', "goal"),
        (b'{"start": 13, "goal": 19, "speed": 2}', "speed"),
        (b'{"start": 13, "goal": 19, "algorithm": "rrt"}', "algorithm"),
        (b'{"start": 13, "goal": ', "payload"),
        (b"\xc1\xc1\xc1", "payload"),
        (msgspec.msgpack.encode([1, 2, 3]), "payload"),
    ],
)
def test_malformed_requests_get_bad_request_replies(client, payload, field):
    sample = _raw_get(client, "corridor/default/plan", payload, None)
    data = sample.payload.to_bytes()
    fmt_json = "json" in str(sample.encoding)
    reply = msgspec.json.decode(data, type=PlanReply) if fmt_json else msgspec.msgpack.decode(data, type=PlanReply)
    assert reply.status == "error" and reply.error.code == "bad_request"
    assert reply.error.field == field


def test_unknown_plant_when_no_instance_answers(service):
    _, endpoint = service
    with client_for(endpoint, plant="elsewhere", timeout=2.0) as other:
        for reply in (other.plan(13, 19), other.stations(), other.health(), other.telemetry(), other.plant()):
            assert reply.status == "error" and reply.error.code == "unknown_plant"
        assert other.instances() == []


def test_stations_plant_health_and_liveliness(service, client):
    svc, _ = service
    sample = _raw_get(client, "corridor/default/stations?format=json", None, None)
    assert "json" in str(sample.encoding)
    stations = msgspec.json.decode(sample.payload.to_bytes(), type=StationsReply)
    assert {"13", "19"} <= {s.id for s in stations.stations} and len(stations.stations) >= 12
    summary = client.plant()
    assert summary.status == "ok" and summary.plant_version == default_backend().version
    assert summary.rows * summary.resolution == pytest.approx(summary.height_m)
    assert summary.vehicles and summary.vehicles[0].min_turning_radius > 0
    assert summary.default_vehicle == summary.vehicles[0].name
    health = client.health()
    assert isinstance(health, HealthReply) and health.healthy and health.state == "serving"
    assert health.instance == svc.instance_id and health.workers == 2
    assert client.instances() == [svc.instance_id]


def test_async_client_plans_concurrently(service, stations):
    _, endpoint = service

    async def main():
        async with AsyncPlannerClient("default", connect=endpoint, mode="client", multicast_scouting=False) as ac:
            replies = await asyncio.gather(ac.plan(16, 19), ac.plan(16, 19), ac.plan(17, 18), ac.health())
            missing = await ac.plan(13, 999)
            return replies, missing

    replies, missing = asyncio.run(main())
    _assert_route(replies[0], stations, "16", "19")
    _assert_route(replies[2], stations, "17", "18")
    assert replies[1].path == replies[0].path
    assert replies[3].healthy
    assert missing.error.code == "unknown_station"


def test_telemetry_adds_up_and_records_are_published():
    with running_service() as (svc, endpoint), client_for(endpoint) as c:
        records: list[RequestRecord] = []
        got = threading.Condition()

        def on_record(sample) -> None:
            with got:
                records.append(msgspec.msgpack.decode(sample.payload.to_bytes(), type=RequestRecord))
                got.notify_all()

        subscriber = c.session.declare_subscriber("corridor/default/telemetry/requests", on_record)
        time.sleep(0.2)
        sent = [
            c.plan(13, 19),
            c.plan(13, 19),
            c.plan(13, 19, algorithm="waypoint"),
            c.plan(13, 999),
            c.plan(13, 19, profile="x"),
            c.plan(19, 13, use_cache=False),
        ]
        summary = c.telemetry()
        assert summary.requests == summary.replies == len(sent) and summary.in_flight == 0
        assert summary.hits + summary.misses + summary.errors == summary.replies
        assert (summary.hits, summary.misses, summary.errors) == (1, 3, 2)
        assert summary.errors_by_code == {"unknown_station": 1, "unknown_vehicle": 1}
        by_name = {a.algorithm: a for a in summary.algorithms}
        assert by_name["roadmap"].replies == 5 and by_name["waypoint"].replies == 1
        road = by_name["roadmap"]
        assert road.hit_total.count == 1 and road.miss_total.count == 2
        assert road.hit_total.p50_ms <= road.miss_total.p50_ms
        assert road.total.p50_ms <= road.total.p95_ms <= road.total.p99_ms <= road.total.max_ms
        assert summary.cache.entries == 2 and summary.cache.leg_entries > 0
        assert summary.queries.get("telemetry") == 1
        with got:
            got.wait_for(lambda: len(records) >= len(sent), timeout=5)
        subscriber.undeclare()
        assert len(records) == len(sent)
        records.sort(key=lambda r: r.received_at)  # publishing order may differ from arrival order
        assert [r.cache for r in records] == ["miss", "hit", "miss", "miss", "miss", "off"]
        assert [r.status for r in records] == [r.status for r in sent]
        assert records[3].error_code == "unknown_station"
        assert all(r.instance == svc.instance_id and r.total_ms > 0 for r in records)
        planned = records[0]
        assert planned.plan_ms > 0 and planned.legs and planned.phases and planned.poses == len(sent[0].path)


def test_overloaded_when_the_queue_is_full():
    with running_service(workers=1, queue_size=1) as (_svc, endpoint), client_for(endpoint) as c:
        replies: list[PlanReply] = []
        lock = threading.Lock()
        barrier = threading.Barrier(6)
        pairs = [(11, 19), (12, 18), (13, 17), (14, 24), (15, 23), (16, 22)]

        def ask(start: int, goal: int) -> None:
            barrier.wait()
            reply = c.plan(start, goal, algorithm="hybrid_astar", use_cache=False, timeout=20)
            with lock:
                replies.append(reply)

        threads = [threading.Thread(target=ask, args=pair) for pair in pairs]
        for t in threads:
            t.start()
        for t in threads:
            t.join(90)
        codes = [r.error.code if r.error else "ok" for r in replies]
        assert len(replies) == 6
        assert codes.count("overloaded") >= 3, codes
        assert set(codes) <= {"ok", "overloaded", "no_path", "timeout"}
        overloaded = next(r for r in replies if r.error and r.error.code == "overloaded")
        assert "queue_size=1" in overloaded.error.message
        summary = c.telemetry()
        assert summary.errors_by_code.get("overloaded") == codes.count("overloaded")
        assert summary.requests == summary.replies == 6


def test_reply_and_payload_limits():
    with running_service(max_poses_per_reply=100, max_payload_bytes=256) as (_svc, endpoint), client_for(endpoint) as c:
        long = c.plan(13, 19)
        assert long.error.code == "bad_request" and long.error.field == "path"
        assert "max_poses_per_reply=100" in long.error.message
        big = c.plan(13, 19, obstacles=[{"type": "circle", "x": 1.0, "y": 1.0, "radius": 0.5}] * 20)
        assert big.error.code == "bad_request" and big.error.field == "payload"
        assert "max_payload_bytes=256" in big.error.message


def test_drain_finishes_in_flight_work_then_leaves():
    with running_service() as (svc, endpoint), client_for(endpoint) as c:
        result: list[PlanReply] = []
        thread = threading.Thread(
            target=lambda: result.append(c.plan(16, 22, algorithm="hybrid_astar", use_cache=False))
        )
        thread.start()
        deadline = time.monotonic() + 10
        while svc.endpoints["default"].telemetry.in_flight() == 0 and time.monotonic() < deadline:
            time.sleep(0.002)
        svc.close()  # drains: the request in flight still gets its reply
        thread.join(60)
        assert len(result) == 1 and result[0].status == "ok", result[0].error
        assert c.instances() == []
        gone = c.health(timeout=1.0)
        # the service was this client's only peer: the session is connected to nothing any more
        assert gone.status == "error" and gone.error.code == "unreachable" and gone.error.field == "connect"


def _copy_plant(src_dir: Path, dst: Path, name: str) -> Path:
    dst.mkdir()
    text = (src_dir / "default_plant.yaml").read_text().replace("name: default", f"name: {name}", 1)
    for f in src_dir.iterdir():
        if f.name.startswith("default_map"):
            shutil.copy(f, dst / f.name)
    path = dst / "plant.yaml"
    path.write_text(text)
    return path


def test_reload_of_a_new_plant_version_invalidates_only_that_plant(tmp_path):
    from corridor.core.plant import default_plant_path

    src = Path(default_plant_path()).parent
    first = _copy_plant(src, tmp_path / "a", "alpha")
    second = _copy_plant(src, tmp_path / "b", "beta")
    backends = [load_backend(first), load_backend(second)]
    with (
        running_service(backends) as (svc, endpoint),
        client_for(endpoint, plant="alpha") as a,
        client_for(endpoint, plant="beta") as b,
    ):
        assert a.plan(13, 19).status == "ok" and b.plan(13, 19).status == "ok"
        assert a.plan(13, 19).cache_hit and b.plan(13, 19).cache_hit
        old_version = a.plant().plant_version
        assert svc.reload() == []  # nothing changed on disk: caches stay
        assert a.plan(13, 19).cache_hit
        first.write_text(first.read_text().replace("description: '", "description: 'reloaded ", 1))
        assert svc.reload() == ["alpha"]
        assert a.plant().plant_version != old_version
        fresh = a.plan(13, 19)
        assert fresh.status == "ok" and not fresh.cache_hit and fresh.plant_version != old_version
        assert b.plan(13, 19).cache_hit  # the other plant kept its cache


def test_request_is_decoded_with_the_public_schema(client):
    """A client that knows only the JSON Schema's field names gets a valid answer."""
    payload = msgspec.json.encode(PlanRequest(start=13, goal=19, request_id="schema"))
    sample = _raw_get(client, "corridor/default/plan", payload, "application/json")
    reply = msgspec.json.decode(sample.payload.to_bytes(), type=PlanReply)
    assert reply.status == "ok" and reply.request_id == "schema"


def test_poses_are_a_choice_of_the_request(client):
    local = client.plan(13, 19)
    sent = client.plan(13, 19, poses="sampled")
    bare = client.plan(13, 19, poses="none")
    assert len(bare.path) == 0 and all(p.start == p.end == 0 for p in bare.parts)
    assert bare.parts[0].geometry == local.parts[0].geometry and bare.spacing == local.spacing
    assert len(sent.path) == len(local.path) > 100
    worst = max(math.hypot(a.x - b.x, a.y - b.y) for a, b in zip(sent.path, local.path, strict=True))
    assert worst < 1e-3 and [p.direction for p in sent.path] == [p.direction for p in local.path]
    coarse = client.plan(13, 19, poses="sampled", spacing=0.5)
    assert coarse.path.spacing == 0.5 and 200 < len(coarse.path) < 400  # each primitive at least one piece
    assert coarse.parts[-1].end == len(coarse.path)
    assert len(msgspec.msgpack.encode(bare)) < len(msgspec.msgpack.encode(coarse)) < len(msgspec.msgpack.encode(sent))
    tiny = client.plan(13, 19, poses="sampled", spacing=0.001)
    assert tiny.status == "error" and tiny.error.code == "bad_request" and tiny.error.field == "spacing"


def test_a_vda5050_order_comes_with_the_plan_on_request(client):
    from corridor.schemas.wire import Vda5050Request

    plain = client.plan(13, 19)
    assert plain.vda5050_order is None
    reply = client.plan(13, 19, request_id="job-7", vda5050=Vda5050Request(version="3.0.0", serial_number="agv-3"))
    order = reply.vda5050_order
    assert reply.status == "ok" and order["version"] == "3.0.0" and order["orderId"] == "job-7"
    assert order["serialNumber"] == "agv-3" and order["nodes"][0]["nodePosition"]["mapId"] == "default"
    assert order["nodes"][0]["nodePosition"]["allowedDeviationXY"] == {"a": 0.1, "b": 0.1, "theta": 0.0}
    assert len(order["edges"]) == len(order["nodes"]) - 1 >= 3
    bad = client.plan(13, 19, vda5050=Vda5050Request(order_update_id=-1))
    assert bad.status == "error" and bad.error.field == "vda5050.order_update_id"
