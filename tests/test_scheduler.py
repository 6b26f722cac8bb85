"""The scheduler pieces without Zenoh: the deadline timer, the fair queue, and the worker pool's
deadlines, fairness and drain with real threads and jobs that record how they ended."""

from __future__ import annotations

import threading
import time

from support.slow_plant import slow_search_plant_file

from corridor.core.planners import plan_route
from corridor.core.request import route_request
from corridor.service.scheduler import TIMER_NAP_S, DeadlineTimer, FairQueue
from corridor.service.workers import Job, WorkerPool


def test_timer_calls_back_in_deadline_order_at_the_deadline():
    timer = DeadlineTimer("test-timer")
    fired: list[tuple[str, float]] = []
    lock = threading.Lock()
    now = time.perf_counter()

    def at(name: str, offset: float) -> None:
        timer.schedule(now + offset, lambda: fired.append((name, time.perf_counter() - (now + offset))) or None)

    try:
        at("c", 0.15)
        at("a", 0.05)
        at("b", 0.10)
        cancelled = timer.schedule(now + 0.07, lambda: fired.append(("x", 0.0)))
        cancelled.cancel()
        at("late", -1.0)  # already due: at once
        time.sleep(0.4)
        with lock:
            names = [name for name, _ in fired]
        assert names == ["late", "a", "b", "c"]
        assert all(lateness < 0.05 for _, lateness in fired[1:]), fired
    finally:
        timer.close()
    assert not timer._thread.is_alive()


def test_timer_sleeps_through_later_deadlines_and_wakes_for_an_earlier_one():
    """A deadline after the timer thread's planned wake-up does not wake it (a request's
    deadline, seconds away); one before it does, and fires at its time."""
    timer = DeadlineTimer("test-timer")
    calls: list[int] = []
    notify = timer._cond.notify
    timer._cond.notify = lambda n=1: calls.append(n) or notify(n)  # count the wake-up calls
    fired = threading.Event()
    try:
        now = time.perf_counter()
        for offset in (60.0, 30.0, 45.0, TIMER_NAP_S + 5.0):
            timer.schedule(now + offset, lambda: None)
        assert calls == []  # each after the thread's planned wake-up (or it is awake and looks itself)
        soon = time.perf_counter() + 0.05
        timer.schedule(soon, fired.set)
        assert fired.wait(TIMER_NAP_S * 4)
        assert time.perf_counter() >= soon
    finally:
        timer.close()
    assert not timer._thread.is_alive()


def test_fair_queue_rotates_clients_and_bounds_each_share():
    q: FairQueue[str] = FairQueue(size=6)
    for i in range(6):
        assert q.admit("flood", f"f{i}")[0]  # alone, the flooder may fill the queue
    ok, evicted, _ = q.admit("calm", "c0")
    assert ok and evicted == "f5"  # full: the flooder's newest gives its place
    assert q.admit("calm", "c1")[:2] == (True, "f4")
    assert q.admit("calm", "c2")[:2] == (True, "f3")
    ok, evicted, why = q.admit("calm", "c3")
    assert not ok and evicted is None and "share" in why  # calm now holds its share of 3
    order = [q.pop() for _ in range(6)]
    assert [item for _, item in order] == ["f0", "c0", "f1", "c1", "f2", "c2"]
    assert q.pop() is None and len(q) == 0


def test_fair_queue_prefers_the_client_with_fewer_running_jobs():
    q: FairQueue[str] = FairQueue(size=10, per_client=4)
    for i in range(4):
        assert q.admit("flood", f"f{i}")[0]
    assert not q.admit("flood", "f4")[0]  # queue_per_client=4
    assert q.pop() == ("flood", "f0")
    assert q.pop() == ("flood", "f1")  # the only client waiting
    q.admit("calm", "c0")
    assert q.pop() == ("calm", "c0")  # flood has 2 running, calm none
    q.finished("flood")
    assert q.running("flood") == 1 and q.remove("flood", "f3") and q.waiting("flood") == 1


class Recorder:
    """Jobs that record how and when they ended."""

    def __init__(self) -> None:
        self.ends: dict[str, tuple[str, float]] = {}
        self.lock = threading.Lock()
        self.t0 = time.perf_counter()

    def job(self, name: str, seconds: float, deadline_s: float, client: str = "anonymous") -> Job:
        def run(_waited: float) -> None:
            time.sleep(seconds)
            self.end(name, "ran")

        def stop(reason: str, _waited: float, running: bool) -> None:
            self.end(name, f"{reason}/{'running' if running else 'waiting'}")

        return Job(run=run, stop=stop, deadline=time.perf_counter() + deadline_s, client=client)

    def end(self, name: str, how: str) -> None:
        with self.lock:
            self.ends.setdefault(name, (how, time.perf_counter() - self.t0))


def test_pool_answers_waiting_and_running_jobs_at_their_deadlines():
    rec = Recorder()
    pool = WorkerPool(1, 8, name="test-planner")
    try:
        assert pool.submit(rec.job("slow", 0.6, 0.2)) is None
        assert pool.submit(rec.job("queued", 0.1, 0.1)) is None
        time.sleep(0.9)
    finally:
        pool.close(1.0)
    how, at = rec.ends["queued"]
    assert how == "deadline/waiting" and 0.1 <= at < 0.15, rec.ends
    how, at = rec.ends["slow"]
    assert how == "deadline/running" and 0.2 <= at < 0.25, rec.ends


def test_pool_drain_answers_waiting_at_once_and_running_at_the_end():
    rec = Recorder()
    pool = WorkerPool(2, 8, name="test-planner")
    for name in ("a", "b"):
        pool.submit(rec.job(name, 2.0, 30.0))
    pool.submit(rec.job("c", 0.1, 30.0))
    time.sleep(0.1)
    began = time.perf_counter()
    waiting, running = pool.close(0.3)
    assert (waiting, running) == (1, 2)
    assert rec.ends["c"][0] == "draining/waiting"
    assert rec.ends["a"][0] == rec.ends["b"][0] == "drained/running"
    assert time.perf_counter() - began < 3.0
    assert pool.submit(rec.job("late", 0.1, 1.0)) == "the instance is shutting down"


def test_pool_gives_a_second_client_workers_while_one_floods():
    rec = Recorder()
    pool = WorkerPool(2, 8, name="test-planner")
    try:
        refused = [pool.submit(rec.job(f"f{i}", 0.2, 30.0, "flood")) for i in range(12)]
        assert refused.count(None) == 8  # alone it may fill the queue
        assert pool.submit(rec.job("calm", 0.05, 30.0, "calm")) is None  # evicts a flood job
        waited_until = time.perf_counter() + 20.0  # order, not a wall-clock bound: a loaded machine is slow
        while not {"calm", "f2"} <= rec.ends.keys() and time.perf_counter() < waited_until:
            time.sleep(0.01)
    finally:
        pool.close(5.0)
    how, at = rec.ends["calm"]
    assert how == "ran", rec.ends
    # f0 and f1 were running; calm takes the first free worker, ahead of the 6 waiting flood jobs
    # (first-come order would run f2 .. f6 before it)
    assert rec.ends["f2"][0] == "ran" and at < rec.ends["f2"][1], rec.ends
    assert sum(1 for h, _ in rec.ends.values() if h == "evicted/waiting") == 1


#: A free-pose Hybrid A* query on the default plant whose search runs ~3-4 s (255k expansions; re-picked when the
#: gear-aware heuristic made the previous one a 60 ms query).
SLOW_START, SLOW_GOAL = (21.93, 19.38, -2.392), (53.73, 39.18, 2.983)


def test_cut_searches_stops_running_and_later_kernels_of_a_thread(tmp_path):
    from corridor.core.plant import load_plant
    from corridor.core.search import PlanStatus, cut_searches, release_cut

    plant = load_plant(slow_search_plant_file(tmp_path))  # no stall fallback: the search runs for seconds
    results: list = []
    started = threading.Event()
    go_on = threading.Event()

    def plan() -> None:
        request = route_request(SLOW_START, SLOW_GOAL, "hybrid_astar", deadline=time.perf_counter() + 30)
        started.set()
        results.append(plan_route(plant, request))
        go_on.wait(10)
        results.append(plan_route(plant, request))  # after the cut: ends at once
        release_cut(threading.get_ident())

    thread = threading.Thread(target=plan)
    thread.start()
    started.wait(10)
    time.sleep(0.8)  # the heuristic field is built, the kernel searching
    began = time.perf_counter()
    cut_searches([thread.ident], time.perf_counter())
    while len(results) < 1 and time.perf_counter() - began < 10:
        time.sleep(0.005)
    stopped_after = time.perf_counter() - began
    go_on.set()
    thread.join(20)
    assert [r.status for r in results] == [PlanStatus.TIMEOUT, PlanStatus.TIMEOUT]
    assert stopped_after < 0.3, stopped_after
    assert results[1].legs[0].expansions < 1000
