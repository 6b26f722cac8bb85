"""``blocked`` replies that no zone route can fix come at once (real Zenoh sessions on loopback, no
multicast): a goal, or a start, held open-ended by a vehicle standing there is answered ``blocked``
naming that vehicle and a cell there, without planning or scheduling the pair's zone-route
alternatives; a vehicle standing on the way still has them planned (another route may pass)."""

from __future__ import annotations

import time

import pytest
from support.service import client_for, running_service

pytestmark = pytest.mark.service


@pytest.fixture(scope="module")
def served(tmp_path_factory):
    with running_service(state_dir=str(tmp_path_factory.mktemp("state"))) as (svc, endpoint):
        c = client_for(endpoint)
        yield svc.endpoints["default"].traffic, c
        c.close()


def _stand(client, vehicle: str, at, depart: float) -> None:
    """``vehicle`` holds where it stands: a reserved plan from ``at`` to itself."""
    reply = client.plan(at, at, vehicle=vehicle, reserve=True, depart_at=depart, timeout=30.0)
    assert reply.status == "ok" and reply.reserved, reply.error


def _blocked_by(reply, holder: str) -> str:
    assert reply.status == "error" and reply.error.code == "blocked", reply.error
    assert f"blocked by vehicle {holder!r} on " in reply.error.message
    resource = reply.error.message.split(" on ", 1)[1].split(":", 1)[0]
    assert "/" in resource  # a cell: <zone>/<i>,<j>
    return reply.error.field


def test_a_goal_or_start_held_by_a_standing_vehicle_is_blocked_at_once(served):
    desk, client = served
    depart = time.time() + 30.0
    _stand(client, "holder", "15", depart)
    to_goal = client.plan("11", "15", vehicle="to-goal", reserve=True, depart_at=depart, timeout=30.0)
    assert _blocked_by(to_goal, "holder") == "goal"
    phases = to_goal.timing.phases or {}
    assert "traffic_schedule" in phases and "traffic_alternatives" not in phases
    from_start = client.plan("15", "11", vehicle="from-start", reserve=True, depart_at=depart, timeout=30.0)
    _blocked_by(from_start, "holder")
    assert desk.alternatives.asked() == 0  # neither planned nor queued: no other route can help
    assert "to-goal" not in desk.store.vehicles("default") and "from-start" not in desk.store.vehicles("default")


def test_a_vehicle_standing_on_the_way_still_has_the_alternatives_planned(served):
    desk, client = served
    depart = time.time() + 30.0
    plain = client.plan("12", "14", poses="sampled", timeout=30.0)
    assert plain.status == "ok"
    middle = len(plain.path.x) // 2
    on_the_way = (plain.path.x[middle], plain.path.y[middle], plain.path.theta[middle])
    _stand(client, "in-the-way", on_the_way, depart)
    before = desk.alternatives.asked()
    reply = client.plan("12", "14", vehicle="passer", reserve=True, depart_at=depart, timeout=30.0)
    assert "traffic_alternatives" in (reply.timing.phases or {})
    if reply.status != "ok":  # no other zone route gets past it
        assert _blocked_by(reply, "in-the-way") == "depart_at"
    assert desk.alternatives.asked() == before + 1  # planned at once: another route may get through
