"""Timed and reserved plans through the service on real Zenoh sessions (loopback, no multicast):
the timed reply fields, bad traffic values, two reserved vehicles head-on in one corridor (the
second waits; an independent space-time check finds no overlap), the reservations key, cancel,
``blocked``, the start check, and the embedded store kept over a restart."""

from __future__ import annotations

import json
import math
import time

import msgspec
import numpy as np
import pytest
from support.service import client_for, default_backend, running_service
from support.spacetime import TimedTrack, overlaps

from corridor.core.path import motion_problems

pytestmark = pytest.mark.service


@pytest.fixture(scope="module")
def served(tmp_path_factory):
    state = tmp_path_factory.mktemp("state")
    with running_service(state_dir=str(state)) as (svc, endpoint):
        c = client_for(endpoint)
        yield svc, endpoint, c, state
        c.close()


def _reservations(client) -> list[dict]:
    replies = list(client.session.get("corridor/default/reservations", timeout=10))
    assert len(replies) == 1 and replies[0].ok is not None
    return json.loads(replies[0].ok.payload.to_bytes())


def _cancel(client, vehicle: str) -> dict:
    replies = list(client.session.get("corridor/default/traffic/cancel", payload=json.dumps({"vehicle": vehicle}),
                                      timeout=10))
    return json.loads(replies[0].ok.payload.to_bytes())


def _assert_timed_and_valid(reply, depart_at: float) -> None:
    assert reply.status == "ok", reply.error
    t = np.asarray(reply.path.t)
    assert len(t) == len(reply.path.x) > 2
    assert t[0] >= depart_at - 1e-9 and np.all(np.diff(t) >= 0)
    assert reply.depart_at == pytest.approx(t[0]) and reply.arrive_at == pytest.approx(t[-1])
    for part in reply.parts:
        assert part.start_t is not None and part.end_t is not None and part.end_t >= part.start_t >= depart_at - 1e-9
    profile = default_backend().plant.profile(reply.profile)
    poses = np.column_stack([reply.path.x, reply.path.y, reply.path.theta, reply.path.gear]).astype(float)
    assert len(profile.checker.path_collisions(poses)) == 0
    assert motion_problems(poses, reply.spacing * 1.6, profile.vehicle.max_curvature) == []


def _track(reply) -> TimedTrack:
    poses = np.column_stack([reply.path.x, reply.path.y, reply.path.theta])
    return TimedTrack(poses, np.asarray(reply.path.t), tuple((w.index, w.start, w.duration) for w in reply.waits))


def _assert_base_ends_before_the_first_wait(reply) -> None:
    """The VDA 5050 order of a timed plan with waits: its base ends at the last node the vehicle
    reaches before its first wait (at the wait pose at the latest), the rest is horizon."""
    nodes = reply.vda5050_order["nodes"]
    released = [n for n in nodes if n["released"]]
    assert 1 <= len(released) < len(nodes)
    assert all(n["released"] for n in nodes[: len(released)])  # a prefix
    wait = reply.waits[0]
    xy = np.column_stack([reply.path.x, reply.path.y])
    last = released[-1]["nodePosition"]
    reached = int(np.argmin(np.hypot(xy[:, 0] - last["x"], xy[:, 1] - last["y"])))
    assert reached <= wait.index + 1
    following = nodes[len(released)]["nodePosition"]  # the first horizon node lies past the wait
    beyond = int(np.argmin(np.hypot(xy[:, 0] - following["x"], xy[:, 1] - following["y"])))
    assert beyond > wait.index


def test_a_timed_plan_carries_times_from_its_departure(served):
    _, _, client, _ = served
    depart = time.time() + 100.0
    reply = client.plan(13, 19, depart_at=depart, poses="sampled")
    _assert_timed_and_valid(reply, depart)
    assert not reply.reserved and reply.plan_id == "" and reply.waits == []
    assert reply.arrive_at - reply.depart_at == pytest.approx(reply.duration, rel=1e-6)
    plain = client.plan(13, 19, poses="sampled")  # the cached plan, untimed
    assert plain.path.t == [] and plain.depart_at is None and plain.parts[0].start_t is None
    assert (plain.vehicle, plain.profile) == ("forklift", "forklift")  # no id: the profile, as old readers read it
    named = client.plan(13, 19, vehicle="agv9")  # a cache hit, with this request's id echoed
    assert named.cache_hit and (named.vehicle, named.profile) == ("agv9", "forklift")


@pytest.mark.parametrize(
    ("fields", "field"),
    [({"depart_at": math.nan}, "depart_at"), ({"depart_at": -1.0}, "depart_at"),
     ({"depart_at": math.inf}, "depart_at"), ({"reserve": True}, "vehicle"), ({"profile": "truck"}, "profile")],
)
def test_bad_traffic_values_are_errors_naming_the_field(served, fields, field):
    _, _, client, _ = served
    payload = msgspec.msgpack.encode({"start": 13, "goal": 19, **fields})  # NaN and inf as they are
    replies = list(client.session.get("corridor/default/plan", payload=payload, encoding="application/msgpack",
                                      timeout=10))
    reply = msgspec.msgpack.decode(replies[0].ok.payload.to_bytes())
    assert reply["status"] == "error" and reply["error"]["field"] == field
    assert reply["error"]["code"] in ("bad_request", "unknown_vehicle")


def test_two_reserved_vehicles_head_on_never_overlap(served):
    _, _, client, _ = served
    depart = time.time() + 30.0
    a = client.plan("11", "15", vehicle="head-a", reserve=True, depart_at=depart, poses="sampled", timeout=30.0)
    b = client.plan("14", "12", vehicle="head-b", reserve=True, depart_at=depart, poses="sampled", timeout=30.0,
                    vda5050={})
    for reply, vehicle in ((a, "head-a"), (b, "head-b")):
        _assert_timed_and_valid(reply, depart)
        assert reply.reserved and "@" in reply.plan_id
        assert (reply.vehicle, reply.profile) == (vehicle, "forklift")  # the id echoed, the profile beside it
    assert not a.waits and b.waits and sum(w.duration for w in b.waits) > 1.0
    _assert_base_ends_before_the_first_wait(b)
    polygon = np.asarray(default_backend().plant.profile(None).vehicle.footprint)
    assert overlaps({"a": [_track(a)], "b": [_track(b)]}, polygon) == []
    listed = _reservations(client)
    held = {w["vehicle"] for w in listed}
    assert {"head-a", "head-b"} <= held
    assert {w["plan_id"] for w in listed if w["vehicle"] == "head-b"} == {b.plan_id}
    assert any(w["end"] is None for w in listed if w["vehicle"] == "head-a")  # it stands at its goal

    # a third vehicle sent to a's goal: blocked, naming a and the resource
    c = client.plan("13", "15", vehicle="head-c", reserve=True, depart_at=depart, poses="sampled", timeout=30.0)
    assert c.status == "error" and c.error.code == "blocked"
    assert "head-a" in c.error.message and "/" in c.error.message
    assert (c.vehicle, c.profile) == ("head-c", "forklift")

    # a's next reserved plan must start where it stands (15), not at 13
    away = client.plan("13", "19", vehicle="head-a", reserve=True, depart_at=a.arrive_at + 1.0, poses="sampled",
                       timeout=30.0)
    assert away.status == "error" and (away.error.code, away.error.field) == ("bad_request", "start")

    assert _cancel(client, "head-a")["released"] > 0
    assert "head-a" not in {w["vehicle"] for w in _reservations(client)}
    assert _cancel(client, "head-b")["released"] > 0


def test_the_embedded_store_keeps_its_windows_over_a_restart(tmp_path):
    depart = time.time() + 60.0
    with running_service(state_dir=str(tmp_path)) as (_, endpoint):
        c = client_for(endpoint)
        reply = c.plan("11", "15", vehicle="kept", reserve=True, depart_at=depart, timeout=30.0)
        assert reply.status == "ok" and reply.reserved
        before = _reservations(c)
        c.close()
    assert before and {w["vehicle"] for w in before} == {"kept"}
    with running_service(state_dir=str(tmp_path)) as (_, endpoint):
        c = client_for(endpoint)
        after = _reservations(c)
        c.close()
    assert after == before


def test_a_late_vehicle_is_re_timed_or_told_with_the_vehicle_it_meets(served):
    _, _, client, _ = served
    got: list[dict] = []
    subscriber = client.session.declare_subscriber(
        "corridor/default/traffic/notice/*", lambda s: got.append(json.loads(s.payload.to_bytes())))
    try:
        depart = time.time() - 20.0  # planned to have left 20 s ago
        p = client.plan("11", "15", vehicle="late-p", reserve=True, depart_at=depart, timeout=30.0)
        assert p.status == "ok", p.error
        def last_end() -> float:  # the end of its last driving window (its goal stand is open-ended)
            return max(w["end"] for w in _reservations(client) if w["vehicle"] == "late-p" and w["end"] is not None)

        before = last_end()
        start = p.parts[0].geometry.start
        client.session.put("corridor/default/traffic/progress/late-p", json.dumps({"x": start[0], "y": start[1]}))
        deadline = time.monotonic() + 10.0
        moved = before
        while time.monotonic() < deadline and moved < before + 15.0:
            time.sleep(0.1)
            moved = last_end()
        assert moved > before + 15.0  # its windows from the reported pose on moved by its lateness

        # a second vehicle now scheduled head-on after the re-timed plan: p late again meets it
        q = client.plan("14", "12", vehicle="late-q", reserve=True, depart_at=time.time(), timeout=30.0)
        assert q.status == "ok", q.error
        time.sleep(2.0)  # p still at its start: later than its margin (1 s) again
        client.session.put("corridor/default/traffic/progress/late-p", json.dumps({"x": start[0], "y": start[1]}))
        deadline = time.monotonic() + 10.0
        while time.monotonic() < deadline and not any(n["vehicle"] == "late-q" for n in got):
            time.sleep(0.1)
        told = {n["vehicle"] for n in got}
        assert {"late-p", "late-q"} <= told
        assert all("late" in n["reason"] for n in got)
    finally:
        subscriber.undeclare()
        for vehicle in ("late-p", "late-q"):
            _cancel(client, vehicle)
