"""A reserved request sent again (its first reply lost: the instance that granted it was killed or
drained, or the client timed out) is answered with the same grant, not refused as a start away
from where the vehicle now stands: grant receipts in both stores (real SQLite and PostgreSQL),
and through the service on real Zenoh sessions (loopback, no multicast)."""

from __future__ import annotations

import contextlib
import json
import math
import time
import uuid
from collections.abc import Iterator
from types import SimpleNamespace

import msgspec
import pytest
from support.postgres import required_postgres_server
from support.service import client_for, running_service

from corridor.clients.attempts import LOST_GRACE_S, Answered, Ended, Lost, PlanAttempts
from corridor.core.traffic.windows import Window
from corridor.schemas.wire import ErrorInfo, PlanReply
from corridor.service.reservations import AlreadyGranted, Receipt, ReservationStore, StaleGrant, open_store

pytestmark = pytest.mark.service  # a real PostgreSQL and real Zenoh sessions


@pytest.fixture(params=["embedded", "postgresql"])
def store(request, tmp_path) -> Iterator[ReservationStore]:
    if request.param == "embedded":
        opened = open_store(None, tmp_path / "r.sqlite")
        yield opened
        opened.close()
        return
    with required_postgres_server() as pg:
        opened = open_store(pg.url, None)
        yield opened
        opened.close()


def _stand(vehicle: str, plan: str, start: float) -> list[Window]:
    return [Window(vehicle, "Z/1,1", start, start + 5.0, plan), Window(vehicle, "Z/2,2", start + 5.0, math.inf, plan)]


def test_a_second_grant_of_the_same_request_raises_already_granted_with_its_receipt(store):
    plant, v = f"p-{uuid.uuid4().hex[:6]}", "re-1"
    store.grant(plant, v, _stand(v, "first@0,0,0", 100.0), truncate_at=100.0, standing=None,
                receipt=Receipt("req-1", "first@0,0,0", 100.0, ((1.0, 2.0),), "path-1"))
    assert store.receipt(plant, v) == Receipt("req-1", "first@0,0,0", 100.0, ((1.0, 2.0),), "path-1")
    # the same request granted again from where the vehicle stood before: refused, the receipt named
    with pytest.raises(AlreadyGranted) as raised:
        store.grant(plant, v, _stand(v, "again@0,0,0", 100.0), truncate_at=100.0, standing=None,
                    receipt=Receipt("req-1", "again@0,0,0", 100.0, (), "path-1"))
    assert raised.value.receipt.plan_id == "first@0,0,0" and raised.value.receipt.waits == ((1.0, 2.0),)
    # another request from the old stand: the plain stand refusal
    with pytest.raises(StaleGrant) as stale:
        store.grant(plant, v, _stand(v, "other@0,0,0", 100.0), truncate_at=100.0, standing=None,
                    receipt=Receipt("req-2", "other@0,0,0", 100.0, (), "path-2"))
    assert not isinstance(stale.value, AlreadyGranted)
    assert {w.plan_id for w in store.active(plant, 0.0)} == {"first@0,0,0"}  # nothing changed
    # the next grant from the stand replaces the receipt
    store.grant(plant, v, _stand(v, "next@0,0,0", 200.0), truncate_at=200.0, standing="first@0,0,0",
                receipt=Receipt("req-3", "next@0,0,0", 200.0, (), "path-3"))
    assert store.receipt(plant, v).request == "req-3"


def _reservations(client) -> list[dict]:
    replies = list(client.session.get("corridor/default/reservations", timeout=10))
    return json.loads(replies[0].ok.payload.to_bytes())


@pytest.mark.parametrize("shared", [False, True], ids=["embedded", "postgresql"])
def test_a_reserved_request_sent_again_gets_the_same_grant(shared):
    with required_postgres_server() if shared else contextlib.nullcontext() as pg:
        settings = {"reservations": pg.url} if pg is not None else {}
        with running_service(**settings) as (_svc, endpoint):
            client = client_for(endpoint)
            try:
                depart = time.time() + 3600.0
                ask = dict(vehicle="again-a", reserve=True, depart_at=depart, poses="sampled", timeout=30.0)
                first = client.plan("11", "15", **ask)
                assert first.status == "ok", first.error
                # another vehicle granted in between: the re-sent request is not scheduled again
                other = client.plan("13", "17", vehicle="again-b", reserve=True, depart_at=depart, poses="sampled",
                                    timeout=30.0)
                assert other.status == "ok", other.error
                again = client.plan("11", "15", **{**ask, "timeout": 20.0})  # a retry carries less time
                assert again.status == "ok", again.error
                assert again.plan_id == first.plan_id
                assert again.path.t == first.path.t and again.path.x == first.path.x
                assert [(w.index, w.start, w.duration) for w in again.waits] == \
                    [(w.index, w.start, w.duration) for w in first.waits]
                held = {w["plan_id"] for w in _reservations(client) if w["vehicle"] == "again-a"}
                assert held == {first.plan_id}
                # a new request from the old start (another departure, or another request id) is refused
                later = client.plan("11", "15", **{**ask, "depart_at": depart + 5.0})
                assert (later.status, later.error.code, later.error.field) == ("error", "bad_request", "start")
                named = client.plan("11", "15", **ask, request_id="another")
                assert (named.status, named.error.code, named.error.field) == ("error", "bad_request", "start")
            finally:
                client.close()




def _zenoh_reply(reply: PlanReply):
    payload = SimpleNamespace(to_bytes=lambda: msgspec.msgpack.encode(reply))
    return SimpleNamespace(ok=SimpleNamespace(payload=payload, encoding="application/msgpack"), err=None)


def _attempts() -> PlanAttempts[PlanReply]:
    live = ["a", "b"]
    return PlanAttempts(lambda exclude: next((i for i in live if i not in exclude), None), lambda left: b"r",
                        PlanReply, 10.0)


SHUTTING = PlanReply(status="error", instance="a", error=ErrorInfo(code="overloaded", message="shutting down"))


def test_a_draining_instance_is_not_asked_twice_its_overloaded_reply_is_sent_on():
    """SIGTERM: the token goes first while the draining instance still runs the request: nothing
    is re-sent then (both instances would schedule and grant it), its ``overloaded`` (its queue
    answered at once) goes on to b; a reply it still gives wins."""
    attempts = _attempts()
    assert attempts.start().send.instance == "a"
    assert attempts.on_event(Lost("a")).send is None
    resent = attempts.on_event(Answered(0, _zenoh_reply(SHUTTING)))
    assert resent.send is not None and resent.send.instance == "b"
    assert not attempts.on_event(Ended(0)).done
    ok = PlanReply(status="ok", instance="b")
    done = attempts.on_event(Answered(1, _zenoh_reply(ok)))
    assert done.done and done.reply == ok
    drained = _attempts()
    drained.start()
    drained.on_event(Lost("a"))
    granted = PlanReply(status="ok", instance="a")
    assert drained.on_event(Answered(0, _zenoh_reply(granted))).reply == granted


def test_a_lost_instance_whose_query_neither_answers_nor_ends_is_asked_elsewhere_after_the_grace():
    now = [0.0]
    live = ["a", "b"]
    attempts = PlanAttempts(lambda exclude: next((i for i in live if i not in exclude), None), lambda left: b"r",
                            PlanReply, 10.0, clock=lambda: now[0])
    attempts.start()
    now[0] = 1.0
    assert attempts.on_event(Lost("a")).send is None
    assert attempts.wait_s() == pytest.approx(LOST_GRACE_S)  # woken for the grace, not the whole wait
    now[0] = 1.0 + LOST_GRACE_S
    resent = attempts.on_event(None)  # nothing came within the grace
    assert resent.send is not None and resent.send.instance == "b" and not resent.done
    assert attempts.wait_s() == pytest.approx(10.0 - now[0])
    late = PlanReply(status="ok", instance="a")  # the first reply wins, whichever attempt
    assert attempts.on_event(Answered(0, _zenoh_reply(late))).reply == late


def test_overloaded_after_the_resend_is_the_answer_when_the_resent_attempt_gets_nothing():
    attempts = _attempts()
    attempts.start()
    attempts.on_event(Lost("a"))
    attempts.on_event(Answered(0, _zenoh_reply(SHUTTING)))
    attempts.on_event(Ended(0))
    attempts._clock = lambda: attempts.end + 1.0  # b's query ran out of time: no further attempt
    done = attempts.on_event(Ended(1))
    assert done.done and done.reply.error.code == "overloaded"
