"""The planning worker pool: a bounded queue feeding threads sized to the cores.

Numba kernels release the GIL, so threads plan in parallel. ``submit`` never blocks: a full
queue returns False at once and the caller answers ``overloaded``. A job whose deadline has
passed while it waited is not run; its ``expire`` callback answers ``timeout`` instead.
Deadlines are ``time.perf_counter()`` values (the clock ``plan_route`` deadlines use).
"""

from __future__ import annotations

import logging
import queue
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

log = logging.getLogger("corridor.service")


@dataclass
class Job:
    """Work for one plan request. ``run(queue_wait_s)`` plans and replies; ``expire(queue_wait_s)``
    replies ``timeout`` when the deadline passed before a worker took the job, or ``overloaded``
    when the pool shut down first. Neither may raise (errors are replies)."""

    run: Callable[[float], None]
    expire: Callable[[float], None]
    deadline: float
    enqueued_at: float = field(default_factory=time.perf_counter)


class WorkerPool:
    """``workers`` planning threads behind a queue of at most ``queue_size`` waiting jobs."""

    def __init__(self, workers: int, queue_size: int, name: str = "planner") -> None:
        self.workers = workers
        self.queue_size = queue_size
        self._queue: queue.Queue[Job | None] = queue.Queue(maxsize=queue_size)
        self._accepting = True
        self._busy = 0
        self._running: dict[int, Job] = {}  # thread ident -> the job it runs
        self._lock = threading.Lock()
        self._threads = [
            threading.Thread(target=self._loop, name=f"{name}-{i}", daemon=True) for i in range(workers)
        ]
        for thread in self._threads:
            thread.start()

    @property
    def depth(self) -> int:
        """Jobs waiting for a worker."""
        return self._queue.qsize()

    @property
    def busy(self) -> int:
        """Jobs being run right now."""
        return self._busy

    @property
    def accepting(self) -> bool:
        """False once ``close`` started."""
        return self._accepting

    def submit(self, job: Job) -> bool:
        """Queue ``job``; False (at once) when the queue is full or the pool is closing."""
        if not self._accepting:
            return False
        try:
            self._queue.put_nowait(job)
        except queue.Full:
            return False
        return True

    def _loop(self) -> None:
        while True:
            job = self._queue.get()
            if job is None:
                return
            waited = time.perf_counter() - job.enqueued_at
            with self._lock:
                self._busy += 1
                self._running[threading.get_ident()] = job
            try:
                if time.perf_counter() >= job.deadline:
                    job.expire(waited)
                else:
                    job.run(waited)
            except Exception:  # noqa: BLE001 - a worker never dies; the job owns its reply
                log.exception("planning job failed outside its own error handling")
            finally:
                with self._lock:
                    self._busy -= 1
                    del self._running[threading.get_ident()]

    def close(self, drain_timeout: float = 10.0) -> int:
        """Stop accepting, let workers finish queued and running jobs for up to
        ``drain_timeout`` seconds, then expire what is left: queued jobs and the jobs still
        running (their own reply comes too late and is dropped), and tell the threads to stop
        (``join`` waits for them). Returns the number of jobs expired."""
        self._accepting = False
        end = time.perf_counter() + drain_timeout
        while (self._queue.qsize() or self._busy) and time.perf_counter() < end:
            time.sleep(0.005)
        expired = 0
        while True:
            try:
                job = self._queue.get_nowait()
            except queue.Empty:
                break
            if job is not None:
                expired += 1
                try:
                    job.expire(time.perf_counter() - job.enqueued_at)
                except Exception:  # noqa: BLE001
                    log.exception("expiring a job failed")
        with self._lock:
            running = list(self._running.values())
        for job in running:
            expired += 1
            try:
                job.expire(time.perf_counter() - job.enqueued_at)
            except Exception:  # noqa: BLE001
                log.exception("expiring a job failed")
        for _ in self._threads:
            self._queue.put(None)
        return expired

    def join(self, grace: float = 1.0) -> bool:
        """After ``close``: wait for the threads to end; a job still running stops at its own
        deadline, so this waits until the latest one plus ``grace``. True when all ended."""
        with self._lock:
            latest = max((job.deadline for job in self._running.values()), default=time.perf_counter())
        for thread in self._threads:
            thread.join(max(0.0, latest - time.perf_counter()) + grace)
        return not any(thread.is_alive() for thread in self._threads)
