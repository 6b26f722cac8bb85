"""Progress frees the windows a vehicle left, on real Zenoh sessions (loopback, no multicast) and
both stores: a report at a pose drops the vehicle's windows ending before that pose's planned
time plus the margin (here a vehicle ahead of its plan); an instance that did not grant the plan
(PostgreSQL: another instance on the same database) acts on it from the shared store; a late
vehicle re-timed without a refusal tells the vehicle following it on ``traffic/notice/<vehicle>``."""

from __future__ import annotations

import json
import time
from collections.abc import Iterator

import pytest
from support.postgres import required_postgres_server
from support.service import client_for, running_service

pytestmark = pytest.mark.service


@pytest.fixture(scope="module")
def pg_url() -> Iterator[str]:
    with required_postgres_server() as running:
        yield running.url


@pytest.fixture(params=["embedded", "postgres"])
def store_settings(request: pytest.FixtureRequest, tmp_path) -> dict:
    """Service settings of one store (embedded: persisted in tmp_path, so a restart shares it)."""
    if request.param == "embedded":
        return {"state_dir": str(tmp_path)}
    return {"reservations": request.getfixturevalue("pg_url")}


def _windows(client, vehicle: str) -> list[dict]:
    replies = list(client.session.get("corridor/default/reservations", timeout=10))
    return [w for w in json.loads(replies[0].ok.payload.to_bytes()) if w["vehicle"] == vehicle]


def _cancel(client, vehicle: str) -> None:
    list(client.session.get("corridor/default/traffic/cancel", payload=json.dumps({"vehicle": vehicle}), timeout=10))


def _wait_for(check, seconds: float = 10.0) -> bool:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        if check():
            return True
        time.sleep(0.1)
    return check()


def _report(client, vehicle: str, reply, k: int) -> float:
    """Put a progress report at pose ``k`` of ``reply``; returns that pose's planned time."""
    client.session.put(f"corridor/default/traffic/progress/{vehicle}",
                       json.dumps({"x": reply.path.x[k], "y": reply.path.y[k], "theta": reply.path.theta[k]}))
    return float(reply.path.t[k])


def _granted(client, vehicle: str, start: str, goal: str, depart_at: float):
    reply = client.plan(start, goal, vehicle=vehicle, reserve=True, depart_at=depart_at, poses="sampled",
                        timeout=30.0)
    assert reply.status == "ok", reply.error
    return reply


def _left_behind(windows: list[dict], planned: float, slack: float) -> list[dict]:
    return [w for w in windows if w["end"] is not None and w["end"] <= planned - slack]


def test_progress_frees_the_windows_the_vehicle_left(store_settings):
    with running_service(**store_settings) as (_, endpoint):
        client = client_for(endpoint)
        try:
            # planned to reach its middle pose in 30 s: it reports being there already (early)
            probe = _granted(client, "prog-a", "11", "15", time.time() + 600.0)
            k = len(probe.path.t) // 2
            _cancel(client, "prog-a")
            reply = _granted(client, "prog-a", "11", "15", time.time() + 30.0 - (probe.path.t[k] - probe.depart_at))
            before = _windows(client, "prog-a")
            planned = _report(client, "prog-a", reply, k)
            assert len(_left_behind(before, planned, 0.0)) > 10
            # freed: every window ending before the pose's planned time plus the margin (1 s)
            assert _wait_for(lambda: _left_behind(_windows(client, "prog-a"), planned + 1.0, 0.0) == [])
            after = _windows(client, "prog-a")
            assert 0 < len(after) < len(before)
            assert any(w["end"] is None for w in after)  # still stands at its goal afterwards
            assert all(w in before for w in after)  # not late: the windows ahead are unchanged
        finally:
            _cancel(client, "prog-a")
            client.close()


def test_an_instance_that_did_not_grant_acts_on_progress(store_settings):
    """The plan granted by one instance; the report handled by another (PostgreSQL) or by the same
    store after a restart (embedded): both know the plan only from the store."""
    with running_service(**store_settings) as (_, endpoint):
        client = client_for(endpoint)
        probe = _granted(client, "prog-b", "11", "15", time.time() + 600.0)
        k = len(probe.path.t) // 2
        _cancel(client, "prog-b")
        reply = _granted(client, "prog-b", "11", "15", time.time() + 30.0 - (probe.path.t[k] - probe.depart_at))
        before = _windows(client, "prog-b")
        client.close()
    with running_service(**store_settings) as (_, endpoint):
        client = client_for(endpoint)
        try:
            planned = _report(client, "prog-b", reply, k)
            assert len(_left_behind(before, planned, 1.5)) > 10
            # the planned time from the store: the vehicle's first window on the reported cell
            # (its footprint reaches a cell before its centre does), plus the margin
            assert _wait_for(lambda: _left_behind(_windows(client, "prog-b"), planned, 1.5) == [])
            assert 0 < len(_windows(client, "prog-b")) < len(before)
        finally:
            _cancel(client, "prog-b")
            client.close()


def test_a_late_vehicle_re_timed_tells_the_vehicle_following_it(store_settings):
    with running_service(**store_settings) as (_, endpoint):
        client = client_for(endpoint)
        got: list[dict] = []
        subscriber = client.session.declare_subscriber(
            "corridor/default/traffic/notice/*", lambda s: got.append(json.loads(s.payload.to_bytes())))
        try:
            depart = time.time() - 20.0  # p planned to have left 20 s ago: 20 s late at its start
            p = _granted(client, "late-p", "11", "15", depart)
            # q leaves from station 12 (which p passes some 8 s after leaving) along the same corridor
            # 45 s after p: after p even once re-timed, but closely
            q = _granted(client, "late-q", "12", "16", depart + 45.0)
            assert not q.waits
            _report(client, "late-p", p, 0)
            assert _wait_for(lambda: any(n["vehicle"] == "late-q" for n in got))
            told = [n for n in got if n["vehicle"] == "late-q"]
            assert "late-p" in told[0]["reason"] and "re-timed and now end closer" in told[0]["reason"]
            assert max(w["end"] for w in _windows(client, "late-p") if w["end"] is not None) > p.arrive_at + 15.0
        finally:
            subscriber.undeclare()
            for vehicle in ("late-p", "late-q"):
                _cancel(client, vehicle)
            client.close()
