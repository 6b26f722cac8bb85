"""Several instances behind one Zenoh router (real sessions on loopback): one answer per
request, load spread by the client over the live instances, one retry on another instance."""

from __future__ import annotations

import asyncio
import contextlib
import time

import pytest
import zenoh
from support.fleet import zenoh_router
from support.service import running_service

from corridor.clients.client import AsyncPlannerClient, PlannerClient, make_config
from corridor.schemas.keys import instance_key, plant_key


@pytest.fixture(scope="module")
def fleet():
    """A router, two in-process instances ``fl-a`` and ``fl-b`` connected to it as peers, and a
    client (client mode) connected to the router."""
    with contextlib.ExitStack() as stack:
        router = stack.enter_context(zenoh_router())
        services = []
        for name in ("fl-a", "fl-b"):
            service, _ = stack.enter_context(
                running_service(instance_id=name, mode="peer", connect=[router], workers=1)
            )
            services.append(service)
        client = stack.enter_context(PlannerClient(connect=router, multicast_scouting=False, timeout=10.0))
        deadline = time.monotonic() + 10
        while client.instances() != ["fl-a", "fl-b"] and time.monotonic() < deadline:
            time.sleep(0.05)
        assert client.instances() == ["fl-a", "fl-b"]
        yield router, services, client


def test_each_request_gets_one_answer_and_load_spreads(fleet):
    router, _, client = fleet
    replies = [client.plan(13, 19, timeout=10.0) for _ in range(20)]
    assert all(r.status == "ok" for r in replies), [r.error for r in replies if r.status != "ok"]
    by_instance = [r.instance for r in replies]
    assert by_instance.count("fl-a") == by_instance.count("fl-b") == 10, by_instance
    session = zenoh.open(make_config(connect=router, multicast_scouting=False))
    try:
        payload = b'{"start": 13, "goal": 19}'
        for key in (instance_key("default", "fl-a"), instance_key("default", "fl-b"), plant_key("default", "plan")):
            got = list(
                session.get(key, payload=payload, consolidation=zenoh.ConsolidationMode.NONE, timeout=10.0)
            )
            assert len(got) == 1 and got[0].ok is not None, key
    finally:
        session.close()


@contextlib.contextmanager
def refusing(service):
    """``service`` answers every plan ``overloaded`` (as while it starts) inside the block."""
    service.state = "starting"
    try:
        yield
    finally:
        service.state = "serving"


def test_overloaded_is_retried_once_on_another_instance(fleet):
    _, (a, b), client = fleet
    with refusing(a):
        replies = [client.plan(13, 19, timeout=5.0) for _ in range(6)]
    assert [r.status for r in replies] == ["ok"] * 6, [r.error for r in replies]
    assert {r.instance for r in replies} == {"fl-b"}
    with refusing(a), refusing(b):
        reply = client.plan(13, 19, timeout=5.0)
    assert reply.status == "error" and reply.error.code == "overloaded", reply
    assert reply.instance in {"fl-a", "fl-b"}


def test_async_client_spreads_and_retries(fleet):
    router, (a, _), _ = fleet

    async def run() -> list:
        async with AsyncPlannerClient(connect=router, multicast_scouting=False) as client:
            for _ in range(50):
                if len(client._watch_live()) == 2:
                    break
                await asyncio.sleep(0.05)
            spread = await asyncio.gather(*(client.plan(13, 19, timeout=10.0) for _ in range(8)))
            with refusing(a):
                retried = await asyncio.gather(*(client.plan(19, 13, timeout=10.0) for _ in range(4)))
            return list(spread), list(retried)

    spread, retried = asyncio.run(run())
    assert all(r.status == "ok" for r in spread + retried)
    assert sorted(r.instance for r in spread) == ["fl-a"] * 4 + ["fl-b"] * 4
    assert {r.instance for r in retried} == {"fl-b"}
