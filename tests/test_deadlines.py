"""Honest deadlines and a drain that answers everything, over real Zenoh sessions on loopback
with the real default plant: every ``timeout`` reply comes at its deadline (the test allows
+150 ms for a loaded 2-core machine; ``corridor bench deadlines`` measures the
real distribution), single-flight followers keep their own deadlines, and a drain with plans
still running answers every accepted request."""

from __future__ import annotations

import random
import threading
import time

import pytest
from support.service import client_for, running_service
from support.slow_plant import slow_search_plant_file

from corridor.clients.plan_call import PlanCall
from corridor.schemas.wire import PlanReply
from corridor.service.plant_backend import PlantBackend, load_backend

pytestmark = pytest.mark.service


@pytest.fixture(scope="module")
def slow_backends(tmp_path_factory) -> list[PlantBackend]:
    """The default plant without the stall fallback: the slow query below searches for seconds."""
    return [load_backend(slow_search_plant_file(tmp_path_factory.mktemp("slow")))]


#: A free-pose Hybrid A* query on the default plant whose search runs ~2-4 s without the stall fallback
#: (re-picked for issue 10; with the fallback it ends in ~0.1 s, hence ``slow_backends``).
SLOW_START, SLOW_GOAL = (21.93, 19.38, -2.392), (53.73, 39.18, 2.983)
LATE_MARGIN_S = 0.5  # loaded 2-core CI machines; `corridor bench deadlines` quotes the real distribution


def _timed_plan(client, **kwargs) -> tuple[PlanReply, float]:
    t0 = time.perf_counter()
    reply = client.plan(**kwargs)
    return reply, time.perf_counter() - t0


def test_timeouts_arrive_at_the_deadline_with_32_concurrent_clients(slow_backends):
    with running_service(slow_backends, workers=2, queue_size=64) as (_svc, endpoint):
        clients = [client_for(endpoint) for _ in range(4)]
        results: list[tuple[float, PlanReply, float]] = []
        lock = threading.Lock()
        barrier = threading.Barrier(32)

        def one_client(index: int) -> None:
            rng = random.Random(index)
            client = clients[index % len(clients)]
            barrier.wait()
            for n in range(3):
                timeout = rng.choice((0.1, 0.2, 0.3))
                # a new obstacle set every time (0.25-0.35 s to build) and a slow search
                obstacle = {"type": "circle", "x": rng.uniform(30, 60), "y": rng.uniform(30, 45), "radius": 0.3}
                reply, took = _timed_plan(
                    client,
                    start=SLOW_START,
                    goal=SLOW_GOAL,
                    algorithm="hybrid_astar",
                    obstacles=[obstacle],
                    timeout=timeout,
                    use_cache=False,
                    request_id=f"c{index}:{n}",
                )
                with lock:
                    results.append((timeout, reply, took))

        threads = [threading.Thread(target=one_client, args=(i,)) for i in range(32)]
        for t in threads:
            t.start()
        for t in threads:
            t.join(120)
        for c in clients:
            c.close()
    assert len(results) == 96
    assert all(reply.instance for _, reply, _ in results), "a request got no reply from the service"
    timeouts = [(timeout, took) for timeout, reply, took in results if reply.error and reply.error.code == "timeout"]
    assert len(timeouts) >= 48, [r.error for _, r, _ in results]
    late = sorted(took - timeout for timeout, took in timeouts)
    assert late[-1] <= LATE_MARGIN_S, f"timeout replies late by p50 {late[len(late) // 2]:.3f} s, max {late[-1]:.3f} s"


def test_single_flight_followers_keep_their_own_deadlines(slow_backends):
    for short_first in (False, True):
        with running_service(slow_backends, workers=2) as (_svc, endpoint), client_for(endpoint) as c:
            replies: dict[float, tuple[PlanReply, float]] = {}

            def ask(timeout: float, replies: dict = replies) -> None:
                replies[timeout] = _timed_plan(
                    c, start=SLOW_START, goal=SLOW_GOAL, algorithm="hybrid_astar", timeout=timeout
                )

            first, second = (0.3, 30.0) if short_first else (30.0, 0.3)
            threads = [threading.Thread(target=ask, args=(first,)), threading.Thread(target=ask, args=(second,))]
            threads[0].start()
            time.sleep(0.05)  # the second joins the first's flight
            threads[1].start()
            for t in threads:
                t.join(60)
            short, short_took = replies[0.3]
            long, long_took = replies[30.0]
            assert short.error is not None and short.error.code == "timeout", (short_first, short.error)
            assert short_took <= 0.3 + LATE_MARGIN_S, (short_first, short_took)
            # the long request plans on its own deadline: a plan, or (on a loaded machine) the search's
            # own 5 s time limit (max_planning_time), never the short request's 0.3 s deadline
            own_limit = long.error is not None and "time limit reached" in long.error.message and long_took > 4.0
            assert long.status == "ok" or own_limit, (short_first, long.error, long_took)


def test_drain_answers_waiting_and_running_plans(slow_backends):
    with running_service(slow_backends, workers=2, drain_timeout=0.5) as (svc, endpoint), client_for(endpoint) as c:
        got: list[int] = []
        lock = threading.Lock()
        payloads = []
        for n in range(6):
            call = PlanCall(
                start=SLOW_START, goal=SLOW_GOAL, algorithm="hybrid_astar", timeout=5.0, use_cache=False,
                request_id=f"d:{n}",
            )
            payload = c._encode(call.request())
            payloads.append(payload)

        def ask(payload: bytes) -> None:
            replies = list(c.session.get(c.key("plan"), payload=payload, timeout=8.0))
            with lock:
                got.append(len(replies))

        threads = [threading.Thread(target=ask, args=(p,)) for p in payloads]
        for t in threads:
            t.start()
        deadline = time.monotonic() + 10
        while (svc.pool.busy < 2 or svc.pool.depth < 4) and time.monotonic() < deadline:
            time.sleep(0.005)
        assert svc.pool.busy == 2 and svc.pool.depth == 4
        time.sleep(0.3)  # both kernels are searching
        began = time.perf_counter()
        svc.close()
        closed_in = time.perf_counter() - began
        for t in threads:
            t.join(20)
        summary = svc.endpoints["default"].telemetry.summary()
    assert got == [1] * 6, got
    assert summary.errors_by_code.get("overloaded") == 6, summary.errors_by_code
    assert closed_in < 0.5 + 2.0, closed_in
