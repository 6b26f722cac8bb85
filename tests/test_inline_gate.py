"""When a plan may run on the Zenoh thread (``service.inline_plans``, ``WorkerPool.run_inline``):
a short plan of a prepared plant, not right after the previous plan callback (a burst), only
while the pool is idle; and the whole-path memo of kept parts (``service.reply_parts``) gives
the replies built part by part, its parts' bytes without poses those of the parts with start and
end 0."""

from __future__ import annotations

import threading
import time

import msgspec

from corridor.core.planners import plan_route
from corridor.core.request import route_request
from corridor.service import inline_plans
from corridor.service.fleet_state import FleetStateHolder
from corridor.service.inline_plans import InlineGate
from corridor.service.plant_backend import load_backend
from corridor.service.replies import reply_from_route
from corridor.service.reply_parts import KeptParts
from corridor.service.workers import Job, WorkerPool


def test_gate_takes_short_plans_of_a_prepared_plant_but_not_a_burst(backend) -> None:
    fleet = FleetStateHolder(backend.plant.name)
    gate = InlineGate()
    pair = route_request("13", "19", "roadmap")
    searched = route_request("13", "19", "hybrid_astar")
    prepared = backend.prepared
    try:
        backend.prepared = True
        now = time.perf_counter()
        assert gate.allows(pair, fleet, backend, now)
        assert not gate.allows(searched, fleet, backend, now)  # a search: a worker
        gate.ended()
        assert not gate.allows(pair, fleet, backend, time.perf_counter())  # came right after: queued behind it
        assert gate.allows(pair, fleet, backend, time.perf_counter() + 2 * inline_plans.IDLE_GAP_S)
        backend.prepared = False
        assert not gate.allows(pair, fleet, backend, time.perf_counter() + 1.0)  # legs not prepared yet
    finally:
        backend.prepared = prepared


def test_run_inline_only_while_the_pool_is_idle() -> None:
    pool = WorkerPool(2, 8)
    started, release = threading.Event(), threading.Event()
    ran: list[str] = []

    def job(name: str, block: bool = False) -> Job:
        def run(_waited: float) -> None:
            if block:
                started.set()
                release.wait(10)
            ran.append(name)

        return Job(run=run, stop=lambda *_: ran.append(f"{name} stopped"), deadline=time.perf_counter() + 30)

    try:
        assert pool.run_inline(job("idle"))  # nothing runs: on this thread, at once
        assert ran == ["idle"]
        assert pool.submit(job("long", block=True)) is None
        assert started.wait(10)
        assert not pool.run_inline(job("while busy"))  # a worker is free, but one job runs: not inline
        release.set()
    finally:
        release.set()
        pool.close(5.0)
    assert ran == ["idle", "long"]


def test_kept_paths_give_the_replies_built_part_by_part() -> None:
    prepared = load_backend(None)  # its own plant: the memos are emptied below
    prepared.prepare(threads=1)
    plant = prepared.plant
    ids = list(plant.stations)
    pairs = [(a, b) for a in ids for b in ids if a != b][::23]
    kept = 0
    for start, goal in pairs:
        result = plan_route(plant, route_request(start, goal, "roadmap"))
        if not result.ok:
            continue
        again = reply_from_route(result, plant, columns=False)  # the preparation kept its path
        for memo in (("reply_paths",), ("reply_parts",)):
            plant.geometry_memo.pop(memo, None)
        fresh = reply_from_route(result, plant, columns=False)  # built part by part
        assert msgspec.msgpack.encode(again) == msgspec.msgpack.encode(fresh)
        if isinstance(again.parts, KeptParts):
            kept += 1
            zeros = [msgspec.structs.replace(p, start=0, end=0) for p in fresh.parts]
            assert again.parts.none_msgpack == msgspec.msgpack.encode(zeros)
    assert kept >= len(pairs) // 2, f"only {kept} of {len(pairs)} station pairs were kept whole"
