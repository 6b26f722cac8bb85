"""The planning worker pool: a fair, bounded queue feeding threads sized to the cores, and a
deadline timer.

Numba kernels release the GIL, so threads plan in parallel. An idle worker waits on a
``SimpleQueue`` of wake-up tokens (one per queued job), not on the queue's condition: waking it
takes no lock back from the submitting thread. ``submit`` never blocks: a refused
job returns the reason at once and the caller answers ``overloaded``. Waiting jobs are kept per
client (``FairQueue``): a worker takes the next job of the client with the fewest running jobs,
and one client holds at most its share of the queue. Every job's deadline is on the
``DeadlineTimer``: when it passes, the job's ``stop("deadline", ...)`` answers ``timeout`` at
once, whether the job is waiting (it is dropped) or running (the worker's late result is then a
no-op for the reply). Deadlines are ``time.perf_counter()`` values (the clock ``plan_route``
deadlines use).

``close(drain_timeout)`` answers every job: waiting ones at once (``stop("draining")``), running
ones at the drain end if still running (``stop("drained")``), after which their Hybrid A*
kernels are cut to stop within milliseconds; then it joins the (non-daemon) worker threads.
"""

from __future__ import annotations

import contextlib
import logging
import os
import queue
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal

from corridor.core.search.cutoff import cut_searches, release_cut

from .scheduler import DeadlineTimer, FairQueue, TimerEntry

log = logging.getLogger("corridor.service")

#: Why a job ends without its own reply: its deadline passed (waiting or running), another
#: client needed its queue place, the pool began draining (waiting) or the drain ended (running).
StopReason = Literal["deadline", "evicted", "draining", "drained"]

#: Seconds ``close`` waits for a worker whose kernel was cut to leave before abandoning it.
JOIN_GRACE_S = 3.0


@dataclass(eq=False)
class Job:
    """Work for one plan request of ``client``. ``run(queue_wait_s)`` plans and replies;
    ``stop(reason, queue_wait_s, running)`` replies without a plan (see StopReason). Neither
    may raise (errors are replies); both must tolerate the other having replied."""

    run: Callable[[float], None]
    stop: Callable[[StopReason, float, bool], None]
    deadline: float
    client: str = "anonymous"
    enqueued_at: float = field(default_factory=time.perf_counter)
    state: Literal["waiting", "running", "done"] = "waiting"
    timer: TimerEntry | None = None


#: Niceness added to planning threads: on a saturated machine the deadline timer and the Zenoh
#: threads (short work, replies) get a core before a long plan does.
WORKER_NICENESS = 5


def _lower_priority() -> None:
    """Lower this thread's scheduling priority by ``WORKER_NICENESS`` (Linux; a no-op elsewhere)."""
    with contextlib.suppress(AttributeError, OSError):  # not Linux, or not permitted
        os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), WORKER_NICENESS)


class WorkerPool:
    """``workers`` planning threads behind a fair queue of at most ``queue_size`` waiting jobs
    (``queue_per_client`` each if > 0, else an equal share per active client)."""

    def __init__(
        self,
        workers: int,
        queue_size: int,
        name: str = "planner",
        *,
        queue_per_client: int = 0,
        timer: DeadlineTimer | None = None,
    ) -> None:
        self.workers = workers
        self.queue_size = queue_size
        self._queue: FairQueue[Job] = FairQueue(queue_size, queue_per_client)
        self._running: dict[int, Job] = {}  # thread ident -> job
        self._cond = threading.Condition()  # guards the queue and ``_running``; ``close`` waits on it
        self._wake: queue.SimpleQueue[None] = queue.SimpleQueue()  # one token per queued job (and per worker at close)
        self._accepting = True
        self._stopping = False
        self._own_timer = timer is None
        self.timer = timer if timer is not None else DeadlineTimer(f"{name}-timer")
        self._threads = [threading.Thread(target=self._loop, name=f"{name}-{i}") for i in range(workers)]
        for thread in self._threads:
            thread.start()

    @property
    def depth(self) -> int:
        """Jobs waiting for a worker."""
        return len(self._queue)

    @property
    def busy(self) -> int:
        """Jobs being run right now."""
        return len(self._running)

    @property
    def accepting(self) -> bool:
        """False once ``close`` started."""
        return self._accepting

    def submit(self, job: Job) -> str | None:
        """Queue ``job``; None when queued, else why not (at once: the queue or the client's
        share is full, or the pool is closing). A job evicted to make room is stopped."""
        with self._cond:
            if not self._accepting:
                return "the instance is shutting down"
            admitted, evicted, why = self._queue.admit(job.client, job)
            if not admitted:
                return why
            job.enqueued_at = time.perf_counter()
            job.timer = self.timer.schedule(job.deadline, lambda: self._on_deadline(job))
            if evicted is not None:
                evicted.state = "done"
                if evicted.timer is not None:
                    evicted.timer.cancel()
        self._wake.put(None)
        if evicted is not None:
            self._stop(evicted, "evicted", running=False)
        return None

    def run_inline(self, job: Job) -> bool:
        """Run ``job`` on the calling thread, now, when the pool is idle (it accepts, nothing waits,
        nothing runs: so at most one job runs this way at a time); False, with nothing done,
        otherwise (``submit`` it then). It counts as running (deadline timer, ``busy``, drain),
        without the hand-off to a worker thread: for short plans, answered on the Zenoh thread."""
        ident = threading.get_ident()
        with self._cond:
            if not self._accepting or len(self._queue) or self._running or not self.workers:
                return False
            job.state = "running"
            job.enqueued_at = time.perf_counter()
            job.timer = self.timer.schedule(job.deadline, lambda: self._on_deadline(job))
            self._running[ident] = job
            self._queue.started(job.client)
        try:
            job.run(0.0)
        except Exception:  # noqa: BLE001 - the job owns its reply
            log.exception("planning job failed outside its own error handling")
        finally:
            self._finish(ident, job)
            release_cut(ident)
        return True

    def _finish(self, ident: int, job: Job) -> None:
        """``job``, run on the thread ``ident``, is done: its timer cancelled; ``close`` woken when
        it waits for the running jobs (idle workers are not: a finished job queues nothing, and
        waking them costs the GIL hand-offs of every reply)."""
        with self._cond:
            job.state = "done"
            if job.timer is not None:
                job.timer.cancel()
            self._running.pop(ident, None)
            self._queue.finished(job.client)
            if not self._accepting:
                self._cond.notify_all()

    def _stop(self, job: Job, reason: StopReason, *, running: bool) -> None:
        try:
            job.stop(reason, time.perf_counter() - job.enqueued_at, running)
        except Exception:  # noqa: BLE001 - the job owns its reply
            log.exception("stopping a planning job failed")

    def _on_deadline(self, job: Job) -> None:
        """On the timer thread: a waiting job leaves the queue; both kinds answer ``timeout``."""
        with self._cond:
            if job.state == "done":
                return
            running = job.state == "running"
            if not running:
                self._queue.remove(job.client, job)
                job.state = "done"
        self._stop(job, "deadline", running=running)

    def _loop(self) -> None:
        ident = threading.get_ident()
        _lower_priority()
        try:
            while True:
                self._wake.get()  # a job was queued (or the pool stops): no lock to take back on waking
                with self._cond:
                    if self._stopping:
                        return
                    taken = self._queue.pop()
                    if taken is None:  # its job left the queue first (deadline, eviction, drain)
                        continue
                    _client, job = taken
                    job.state = "running"
                    self._running[ident] = job
                try:
                    job.run(time.perf_counter() - job.enqueued_at)
                except Exception:  # noqa: BLE001 - a worker never dies; the job owns its reply
                    log.exception("planning job failed outside its own error handling")
                finally:
                    self._finish(ident, job)
        finally:
            release_cut(ident)

    def close(self, drain_timeout: float = 10.0) -> tuple[int, int]:
        """Stop accepting; answer waiting jobs at once (``draining``); give running jobs up to
        ``drain_timeout`` seconds, then answer those left (``drained``) and cut their kernels;
        join the workers (abandoning, with a warning, one that does not leave within
        ``JOIN_GRACE_S``: it can no longer reply). Returns (waiting, running) jobs stopped."""
        with self._cond:
            self._accepting = False
            waiting = self._queue.clear()
            for job in waiting:
                job.state = "done"
                if job.timer is not None:
                    job.timer.cancel()
        for job in waiting:
            self._stop(job, "draining", running=False)
        end = time.perf_counter() + drain_timeout
        with self._cond:
            while self._running and time.perf_counter() < end:
                self._cond.wait(max(0.0, end - time.perf_counter()))
            left = dict(self._running)
            self._stopping = True
        for _ in self._threads:
            self._wake.put(None)
        for job in left.values():
            self._stop(job, "drained", running=True)
        if left:
            cut_searches(left, time.perf_counter())
        for thread in self._threads:
            thread.join(JOIN_GRACE_S)
            if thread.is_alive():
                log.warning("worker %s still busy after the drain; abandoned (it cannot reply)", thread.name)
        if self._own_timer:
            self.timer.close()
        return len(waiting), len(left)
