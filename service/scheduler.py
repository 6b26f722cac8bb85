"""The pieces the worker pool schedules with, free of Zenoh and planning:

- ``DeadlineTimer``: one thread with a heap of deadlines; calls each callback at its time (the
  service answers ``timeout`` from here, not from a worker).
- ``FairQueue``: waiting jobs per client; a worker takes the next job of the client with the
  fewest running jobs (ties in round-robin order), and a client may hold at most its share of
  the queue, so one client cannot take every worker and the whole queue.

Deadlines are ``time.perf_counter()`` values.
"""

from __future__ import annotations

import heapq
import itertools
import logging
import math
import threading
import time
from collections import OrderedDict, deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Generic, TypeVar

log = logging.getLogger("corridor.service")

T = TypeVar("T")


@dataclass(order=True)
class TimerEntry:
    """One scheduled callback; ``cancel()`` keeps it from running."""

    at: float
    seq: int
    callback: Callable[[], None] = field(compare=False)
    cancelled: bool = field(default=False, compare=False)

    def cancel(self) -> None:
        self.cancelled = True


#: Longest the timer thread sleeps (s) even with nothing due sooner: a new deadline after its
#: planned wake-up then needs no wake-up call (``DeadlineTimer.schedule``).
TIMER_NAP_S = 0.5


class DeadlineTimer:
    """Runs callbacks at their deadlines on one thread (``name``). Callbacks must be short and
    must not raise (an exception is logged). ``close`` stops the thread; callbacks not yet due
    are dropped. The thread sleeps until the earliest deadline or ``TIMER_NAP_S``, whichever is
    sooner; ``schedule`` wakes it only for a deadline before that (a plan request's deadline,
    seconds away, usually is not: no thread hand-off per request)."""

    def __init__(self, name: str = "planner-timer") -> None:
        self._heap: list[TimerEntry] = []
        self._seq = itertools.count()
        self._cond = threading.Condition()
        self._stopped = False
        self._wake_at = -math.inf  # when the thread wakes next by itself (perf_counter; -inf: awake)
        self._thread = threading.Thread(target=self._loop, name=name)
        self._thread.start()

    def schedule(self, at: float, callback: Callable[[], None]) -> TimerEntry:
        """Call ``callback`` at ``at`` (now, on the timer thread, if ``at`` has passed)."""
        entry = TimerEntry(at, next(self._seq), callback)
        with self._cond:
            heapq.heappush(self._heap, entry)
            if at < self._wake_at:
                self._wake_at = -math.inf  # one wake-up call is enough
                self._cond.notify()
        return entry

    def __len__(self) -> int:
        return len(self._heap)

    def _loop(self) -> None:
        while True:
            with self._cond:
                while not self._stopped:
                    while self._heap and self._heap[0].cancelled:
                        heapq.heappop(self._heap)
                    now = time.perf_counter()
                    if self._heap and self._heap[0].at <= now:
                        break
                    self._wake_at = min(self._heap[0].at, now + TIMER_NAP_S) if self._heap else now + TIMER_NAP_S
                    self._cond.wait(self._wake_at - now)
                    self._wake_at = -math.inf
                if self._stopped:
                    return
                entry = heapq.heappop(self._heap)
            try:
                entry.callback()
            except Exception:  # noqa: BLE001 - the timer never dies
                log.exception("a deadline callback failed")

    def close(self, timeout: float = 5.0) -> None:
        """Stop the thread (waits up to ``timeout`` for a running callback)."""
        with self._cond:
            self._stopped = True
            self._heap.clear()
            self._cond.notify()
        if self._thread is not threading.current_thread():
            self._thread.join(timeout)


class FairQueue(Generic[T]):
    """Waiting items per client key, bounded by ``size`` in all and by each client's share:
    ``per_client`` if > 0, else ``max(1, size // clients)`` where ``clients`` counts the clients
    with waiting or running items (the newcomer included). Not thread-safe: the caller locks."""

    def __init__(self, size: int, per_client: int = 0) -> None:
        self.size = size
        self.per_client = per_client
        self._waiting: OrderedDict[str, deque[T]] = OrderedDict()  # round-robin order
        self._running: dict[str, int] = {}
        self._count = 0

    def __len__(self) -> int:
        return self._count

    def waiting(self, client: str) -> int:
        """Items of ``client`` waiting."""
        queue = self._waiting.get(client)
        return len(queue) if queue else 0

    def running(self, client: str) -> int:
        """Items of ``client`` taken and not yet finished."""
        return self._running.get(client, 0)

    def share(self, client: str) -> int:
        """How many waiting items ``client`` may hold right now."""
        if self.per_client > 0:
            return min(self.per_client, self.size)
        active = set(self._waiting) | {c for c, n in self._running.items() if n}
        active.add(client)
        return max(1, self.size // len(active))

    def admit(self, client: str, item: T) -> tuple[bool, T | None, str]:
        """Queue ``item`` for ``client``. Returns ``(admitted, evicted, why_not)``: when the
        queue is full but ``client`` is under its share, the newest item of the client furthest
        over its share is evicted (the caller answers it); ``why_not`` explains a refusal."""
        share = self.share(client)
        mine = self.waiting(client)
        if mine >= share:
            return (
                False,
                None,
                (
                    f"client {client!r} already has {mine} plan requests waiting, its share of the queue "
                    f"(queue_size={self.size}, {self._share_rule()})"
                ),
            )
        evicted: T | None = None
        if self._count >= self.size:
            over = max(self._waiting, key=lambda c: len(self._waiting[c]))
            if len(self._waiting[over]) <= share:
                return False, None, f"{self._count} plan requests already wait (queue_size={self.size})"
            evicted = self._waiting[over].pop()
            self._count -= 1
            if not self._waiting[over]:
                del self._waiting[over]
        self._waiting.setdefault(client, deque()).append(item)
        self._count += 1
        return True, evicted, ""

    def _share_rule(self) -> str:
        return f"queue_per_client={self.per_client}" if self.per_client > 0 else "an equal share per active client"

    def pop(self) -> tuple[str, T] | None:
        """The next item to run (counted as running for its client until ``finished``): the
        client with the fewest running items first, ties in round-robin order."""
        if not self._waiting:
            return None
        client = min(self._waiting, key=lambda c: self._running.get(c, 0))  # first minimum = RR order
        queue = self._waiting.pop(client)
        item = queue.popleft()
        if queue:
            self._waiting[client] = queue  # to the back of the round
        self._count -= 1
        self._running[client] = self._running.get(client, 0) + 1
        return client, item

    def started(self, client: str) -> None:
        """An item of ``client`` runs without having waited (counted as ``pop`` counts it)."""
        self._running[client] = self._running.get(client, 0) + 1

    def finished(self, client: str) -> None:
        """An item ``pop`` returned for ``client`` is done."""
        left = self._running.get(client, 0) - 1
        if left > 0:
            self._running[client] = left
        else:
            self._running.pop(client, None)

    def remove(self, client: str, item: T) -> bool:
        """Take a waiting item out (its deadline passed); False if it is not waiting."""
        queue = self._waiting.get(client)
        if not queue:
            return False
        try:
            queue.remove(item)
        except ValueError:
            return False
        self._count -= 1
        if not queue:
            del self._waiting[client]
        return True

    def clear(self) -> list[T]:
        """Every waiting item, in arrival order per client; the queue is empty afterwards."""
        items = [item for queue in self._waiting.values() for item in queue]
        self._waiting.clear()
        self._count = 0
        return items
