"""Reserved plans and deadlines through the service on real Zenoh sessions (loopback, no
multicast): a reserved request answered ``timeout`` never holds a window (the query is claimed
before its grant, nothing is granted past its deadline), one answered with a plan always does;
a reserved cache hit (scheduled on a worker) reports its schedule and grant phases."""

from __future__ import annotations

import json
import time

import pytest
from support.service import client_for, running_service

pytestmark = pytest.mark.service


def _held_by(client) -> dict[str, set[str]]:
    replies = list(client.session.get("corridor/default/reservations", timeout=10))
    assert len(replies) == 1 and replies[0].ok is not None
    held: dict[str, set[str]] = {}
    for w in json.loads(replies[0].ok.payload.to_bytes()):
        held.setdefault(w["vehicle"], set()).add(w["plan_id"])
    return held


def _cancel(client, vehicle: str) -> None:
    replies = list(client.session.get("corridor/default/traffic/cancel", payload=json.dumps({"vehicle": vehicle}),
                                      timeout=10))
    assert len(replies) == 1 and replies[0].ok is not None


def test_a_timeout_reply_never_holds_a_window_and_a_plan_always_does():
    with running_service() as (_, endpoint):
        client = client_for(endpoint)
        try:
            first = client.plan("11", "15", timeout=30.0)  # the path in the plan cache: the schedule is the work left
            assert first.status == "ok", first.error
            base = time.time() + 100.0
            outcomes = {}
            # deadlines from far too short to ample; each vehicle cancelled after its check (its goal stand
            # would block the next one)
            for i, timeout in enumerate([0.0005, 0.001, 0.002, 0.004, 0.008, 0.015, 0.03, 0.06, 0.12, 30.0] * 2):
                vehicle = f"deadline-{i}"
                reply = client.plan("11", "15", vehicle=vehicle, reserve=True, depart_at=base + 60.0 * i,
                                    timeout=timeout)
                assert reply.status == "ok" or reply.error.code == "timeout", reply.error
                outcomes[vehicle] = reply
                time.sleep(0.2)  # a grant landing after its reply would show up by now
                held = _held_by(client).get(vehicle)
                if reply.status == "ok":
                    assert reply.reserved and held == {reply.plan_id}
                else:
                    assert held is None, f"{vehicle} was answered timeout but holds windows of {held}"
                _cancel(client, vehicle)
            assert any(r.status == "ok" for r in outcomes.values())
            assert any(r.status != "ok" for r in outcomes.values()), "no deadline was short enough: cannot fail"
        finally:
            client.close()


def test_a_reserved_cache_hit_reports_its_schedule_and_grant():
    with running_service() as (_, endpoint):
        client = client_for(endpoint)
        try:
            assert client.plan("13", "19", timeout=30.0).status == "ok"
            reply = client.plan("13", "19", vehicle="hit-1", reserve=True, depart_at=time.time() + 60.0,
                                timeout=30.0)
            assert reply.status == "ok" and reply.reserved and reply.cache_hit
            assert {"traffic_schedule", "traffic_grant"} <= set(reply.timing.phases)
            assert (reply.vehicle, reply.profile) == ("hit-1", "forklift")
        finally:
            client.close()
