"""The cache-hit fast path (service/route_memo.py): a repeated request skips decoding and
checks, yet gets the same answer, the same errors and its own request id; the memo is bounded
and forgets a replaced plant."""

from __future__ import annotations

import msgspec
import pytest
from support.service import client_for, default_backend, running_service

from corridor.schemas.wire import CircleObstacle, PlanReply, PlanRequest, Pose, Vda5050Request
from corridor.service.cache import plan_key
from corridor.service.plant_backend import load_backend
from corridor.service.route_memo import RouteMemo, memo_key
from corridor.service.settings import ServiceSettings


@pytest.fixture(scope="module")
def served():
    with running_service() as (svc, endpoint), client_for(endpoint) as client:
        yield svc, client


#: The encoding of a query whose payload comes without one (zenoh 1.x)
DEFAULT_ENCODING = "zenoh/bytes"


def _ask(client, payload: bytes) -> PlanReply:
    replies = list(client.session.get("corridor/default/plan", payload=payload, timeout=30))
    assert len(replies) == 1 and replies[0].ok is not None
    return msgspec.msgpack.decode(replies[0].ok.payload.to_bytes(), type=PlanReply)


@pytest.mark.service
def test_the_same_bytes_again_are_a_hit_with_the_same_plan(served):
    svc, client = served
    memo = svc.endpoints["default"].admission.routes
    payload = msgspec.msgpack.encode({"start": 13, "goal": 17})
    first = _ask(client, payload)
    assert first.status == "ok" and not first.cache_hit
    assert memo.known(payload, DEFAULT_ENCODING, svc.endpoints["default"].backend) is not None
    hits_before = svc.cache.lru.hits
    again = _ask(client, payload)
    assert again.status == "ok" and again.cache_hit and svc.cache.lru.hits == hits_before + 1
    assert again.parts == first.parts and again.metrics == first.metrics and again.duration == first.duration
    assert again.timing.total_ms > 0 and again.timing.decode_ms >= 0
    # another request id is another payload: remembered too, each reply names its own id
    for rid in ("agv1:1", "agv1:2"):
        reply = _ask(client, msgspec.msgpack.encode({"start": 13, "goal": 17, "request_id": rid}))
        assert reply.cache_hit and reply.request_id == rid
        assert _ask(client, msgspec.msgpack.encode({"start": 13, "goal": 17, "request_id": rid})).request_id == rid


@pytest.mark.parametrize(
    ("request_", "code", "field"),
    [
        ({"start": 13, "goal": 17, "timeout": -1.0}, "bad_request", "timeout"),
        ({"start": 13, "goal": 999}, "unknown_station", "goal"),
        ({"start": 13, "goal": 17, "profile": "hovercraft"}, "unknown_vehicle", "profile"),
        ({"start": 13, "goal": 17, "spacing": 0.0}, "bad_request", "spacing"),
    ],
)
@pytest.mark.service
def test_a_rejected_request_is_never_remembered(served, request_, code, field):
    svc, client = served
    payload = msgspec.msgpack.encode(request_)
    for _ in range(2):
        reply = _ask(client, payload)
        assert reply.status == "error" and reply.error.code == code and reply.error.field == field
    endpoint = svc.endpoints["default"]
    assert endpoint.admission.routes.known(payload, DEFAULT_ENCODING, endpoint.backend) is None


def test_only_station_requests_without_obstacles_or_orders_are_remembered():
    assert memo_key(PlanRequest(start=13, goal="17")) is not None
    assert memo_key(PlanRequest(start=13, goal="17")) != memo_key(PlanRequest(start="13", goal="17"))
    assert memo_key(PlanRequest(start=13, goal=17, timeout=2.0)) != memo_key(PlanRequest(start=13, goal=17))
    assert memo_key(PlanRequest(start=Pose(1.0, 2.0, 0.0), goal=17)) is None
    assert memo_key(PlanRequest(start=13, goal=17, obstacles=[CircleObstacle(1.0, 2.0, 0.5)])) is None
    assert memo_key(PlanRequest(start=13, goal=17, vda5050=Vda5050Request())) is None


def test_the_memo_is_bounded_and_forgets_a_replaced_plant():
    backend = default_backend()
    memo = RouteMemo(ServiceSettings(), plan_key, max_routes=2)
    routes = [memo.route(PlanRequest(start=13, goal=goal), backend, 0.0) for goal in (17, 19, 21)]
    assert len(memo) <= 2
    for goal, (route, key) in zip((17, 19, 21), routes, strict=True):
        assert route.goal == str(goal) and key.goal == ("station", str(goal))
    again, _ = memo.route(PlanRequest(start=13, goal=21, timeout=3.0), backend, 10.0)
    assert again.deadline == pytest.approx(13.0)
    request = PlanRequest(start=13, goal=17)
    route, key = memo.route(request, backend, 0.0)
    memo.remember(b"x", None, "msgpack", request, route, 0.0, key)
    assert memo.known(b"x", None, backend) is not None and memo.known(b"x", "application/json", backend) is None
    other = load_backend(None)  # a reload builds a new backend: nothing of the old one is reused
    assert memo.known(b"x", None, other) is None and len(memo) == 0


@pytest.mark.service
def test_a_template_hit_is_the_bytes_encode_outcome_gives(served):
    """The pre-encoded hit reply, rendered with some timings, is byte for byte the reply the
    ordinary path encodes with the same timings; asking the same bytes again uses it."""
    from corridor.schemas.wire import Timing
    from corridor.service.codec import encode
    from corridor.service.hit_template import hit_template

    svc, client = served
    payload = msgspec.msgpack.encode({"start": 13, "goal": 19, "request_id": "agv9:7", "poses": "sampled"})
    first = _ask(client, payload)
    assert first.status == "ok"
    for _ in range(3):
        again = _ask(client, payload)
        assert again.cache_hit and again.request_id == "agv9:7" and len(again.path) == len(first.path) > 100
        assert again.timing.total_ms > 0 and again.timing.queue_ms == 0.0 and again.timing.legs == []
    endpoint = svc.endpoints["default"]
    known = endpoint.admission.routes.known(payload, DEFAULT_ENCODING, endpoint.backend)
    assert known is not None and known.template is not None and known.template.entry is svc.cache.get(known.key)
    request = known.request
    template = hit_template(known.template.entry, request, svc.instance_id)
    assert template is not None
    template.render_ms = 0.25
    rendered = template.render(1.5, 0.125)
    expected = known.template.entry.reply_for(
        "msgpack",
        request.poses,
        request.spacing,
        cache_hit=True,
        shared=False,
        request_id="agv9:7",
        instance=svc.instance_id,
        timing=Timing(total_ms=1.5, decode_ms=0.125, encode_ms=0.25, phases={}, legs=[]),
    )
    assert rendered == encode(expected, "msgpack")
    assert hit_template(known.template.entry, msgspec.structs.replace(request, spacing=0.25), "x") is None


@pytest.mark.service
def test_template_hits_are_counted_and_recorded():
    """Hits answered from a template count in telemetry and publish their records like others."""
    import time

    with running_service(workers=1) as (svc, endpoint), client_for(endpoint) as client:
        records = []
        sub = client.session.declare_subscriber("corridor/default/telemetry/requests", lambda s: records.append(s))
        payload = msgspec.msgpack.encode({"start": 13, "goal": 17})
        for _ in range(6):
            assert _ask(client, payload).status == "ok"
        deadline = time.monotonic() + 10
        while len(records) < 6 and time.monotonic() < deadline:
            time.sleep(0.05)
        sub.undeclare()
        summary = client.telemetry()
        assert summary.requests == summary.replies == 6 and summary.hits == 5 and summary.misses == 1
        from corridor.schemas.wire import RequestRecord

        decoded = [msgspec.msgpack.decode(r.payload.to_bytes(), type=RequestRecord) for r in records]
        assert len(decoded) == 6 and [r.cache for r in decoded].count("hit") == 5
        assert all(r.status == "ok" and r.start == "13" and r.goal == "17" for r in decoded)
        assert len({(r.poses, r.vehicle, r.algorithm, r.format, r.plant_version) for r in decoded}) == 1
        assert all(r.total_ms > 0 and r.received_at > 0 for r in decoded)
        hits = [r for r in decoded if r.cache == "hit"]
        assert all(r.queue_ms == 0 and r.plan_ms == 0 for r in hits)
        assert len({r.total_ms for r in hits}) == len({r.received_at for r in hits}) == 5  # each its own
