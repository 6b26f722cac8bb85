"""Short plans on the Zenoh thread (``inline_plans``, ``WorkerPool.run_inline``): an
uncached roadmap station pair of a prepared plant is answered without waiting for a worker when
one is free, with the same reply as through the pool; a search, or any plan while every worker
is busy, goes through the queue."""

from __future__ import annotations

import threading
import time

import msgspec
import pytest
from support.service import client_for, running_service
from support.slow_plant import slow_search_plant_file

from corridor.service import inline_plans
from corridor.service.plant_backend import load_backend

pytestmark = pytest.mark.service

SLOW_START, SLOW_GOAL = (21.93, 19.38, -2.392), (53.73, 39.18, 2.983)


def _content(reply) -> bytes:
    """A reply without its timing and instance (what differs between two answers of one plan)."""
    return msgspec.json.encode(msgspec.structs.replace(reply, timing=None, instance=None))


def test_short_plans_skip_the_queue_only_while_a_worker_is_free(tmp_path, monkeypatch):
    monkeypatch.setattr(inline_plans, "INLINE_PLANS", True)  # the default (docs/service.md); set for clarity
    slow = [load_backend(slow_search_plant_file(tmp_path))]  # no stall fallback: the slow search runs
    with running_service(slow, prepare="before_ready", workers=1) as (svc, endpoint), client_for(endpoint) as c:
        inline = c.plan(13, 19, algorithm="roadmap", use_cache=False, poses="none")
        assert inline.status == "ok" and inline.timing.queue_ms == 0.0
        assert set(inline.timing.phases) >= {"admit", "dispatch", "reply_build", "hand_back", "reply_fields"}
        searched = c.plan(13, 19, algorithm="hybrid_astar", use_cache=False, poses="none")
        assert searched.status == "ok" and searched.timing.queue_ms > 0.0  # a search: through the pool
        slow: list = []
        with client_for(endpoint) as other:
            busy = threading.Thread(target=lambda: slow.append(other.plan(
                SLOW_START, SLOW_GOAL, algorithm="hybrid_astar", use_cache=False, timeout=3.0, poses="none")))
            busy.start()
            end = time.monotonic() + 10.0
            while svc.pool.busy == 0 and time.monotonic() < end:
                time.sleep(0.001)
            assert svc.pool.busy == 1, "the slow search never started"
            queued = c.plan(13, 19, algorithm="roadmap", use_cache=False, poses="none", timeout=10.0)
            busy.join(30)
        assert slow and slow[0].instance  # the slow search was answered (a path or its timeout)
        assert queued.status == "ok" and queued.timing.queue_ms > 0.0  # it waited for the one worker
        assert _content(queued) == _content(inline)
