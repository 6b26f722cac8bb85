"""The send-and-retry decisions of one plan request, without any I/O: ``PlanAttempts`` is told
what happened (a reply, the end of a query, the loss of an instance, or nothing within the wait)
and answers what to do next. Both clients drive it, the blocking one from a queue and the
asyncio one from the loop (docs/service.md, *Several instances*)."""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Generic, TypeVar

from .replies import decode_reply

#: Extra seconds the client waits beyond the request's own timeout, so the service's
#: ``timeout`` reply arrives before the Zenoh query gives up.
REPLY_MARGIN_S = 1.0
#: A reply worth asking another instance about instead (the instance is full or shutting down).
RETRY_CODES = frozenset({"overloaded"})
#: Time a retry needs at least to be worth sending (seconds).
MIN_RETRY_S = 0.05
#: Attempts one plan request makes at the most: the first query and one retry; one more when an
#: attempt ended without any reply (nobody serves its key: a forged or stale token, or a route to an
#: instance that just died), so the chain can be instance key -> shared key -> another instance.
MAX_ATTEMPTS = 2
#: The shortest Zenoh query timeout a send is given (seconds).
MIN_QUERY_S = 0.01
#: Seconds after the loss of the instance asked (its token went while its query was open) before
#: the request is sent elsewhere anyway: a draining instance answers within its drain (or answers
#: ``overloaded``), and a router ends a killed instance's queries at once; this bounds the wait when
#: neither happens (seen once in 780 bench requests after a kill -9: no end for 3 s).
LOST_GRACE_S = 3.0

R = TypeVar("R")


class Ended:
    """The query sent as attempt ``attempt`` ended (all its replies, if any, came before)."""

    __slots__ = ("attempt",)

    def __init__(self, attempt: int) -> None:
        self.attempt = attempt


class Lost:
    """The liveliness token of ``instance`` went (it stopped, crashed or was killed)."""

    __slots__ = ("instance",)

    def __init__(self, instance: str) -> None:
        self.instance = instance


class Answered:
    """A reply (a Zenoh reply, not yet decoded) to attempt ``attempt``."""

    __slots__ = ("attempt", "reply")

    def __init__(self, attempt: int, reply: Any) -> None:
        self.attempt, self.reply = attempt, reply


#: What the transport hands ``PlanAttempts.on_event``; None: nothing came within the wait.
Event = Ended | Lost | Answered | None


@dataclass(frozen=True, slots=True)
class Send:
    """A plan query to send: attempt number, instance (None: the plant's shared key), payload
    and Zenoh query timeout."""

    attempt: int
    instance: str | None
    payload: bytes
    timeout: float


@dataclass(frozen=True, slots=True)
class Step(Generic[R]):
    """What the transport does next: send ``send`` (when set) and wait for the next event, or, once
    ``done``, return ``reply`` (None: no usable reply came; the transport builds the no-reply error)."""

    send: Send | None = None
    done: bool = False
    reply: R | None = None


class PlanAttempts(Generic[R]):
    """One plan request's attempts: the first query goes to one live instance's own key (the
    client's round robin, ``choose``, which skips suspect instances), and it is sent **once more**
    within the same wait: to another instance when the first answers ``overloaded``; to the
    plant's **shared key** when it ends without any reply before its timeout (nobody serves that
    instance key: ``suspect(instance)`` is told, and only real instances serve the shared key).
    The loss of the instance asked (its token goes) sends nothing while its query is open (a
    draining instance still answers it; a killed one's query ends at once, which re-sends it),
    for ``LOST_GRACE_S`` at most (the transport waits ``wait_s()``); a loss does re-send at once
    an attempt on the shared key, or one whose query has ended. A query that
    ended without any reply does not use up the retry: one more attempt goes out (instance key ->
    shared key -> another instance, three at most). Without any known instance the query goes to
    the shared key (twice at most). The first real reply wins; a late reply to an earlier attempt
    still counts. When no usable reply came, ``unreachable()`` says whether every query ended
    without any reply (nothing serves the plant's keys) rather than running out of time.

    ``choose(exclude)`` names the next live instance not in ``exclude`` (or None);
    ``payload_for(left)`` encodes the request, ``left`` None for the first attempt, else the
    seconds still left; replies decode as ``kind``; ``wait`` is the whole wait in seconds;
    ``suspect(instance)`` is called for an instance whose key got a query that ended without a reply."""

    def __init__(
        self,
        choose: Callable[[Sequence[str]], str | None],
        payload_for: Callable[[float | None], bytes],
        kind: type[R],
        wait: float,
        clock: Callable[[], float] = time.monotonic,
        suspect: Callable[[str], None] | None = None,
    ) -> None:
        self._choose, self._payload_for, self._kind, self._clock = choose, payload_for, kind, clock
        self._suspect = suspect
        self.end = clock() + wait
        self.tried: list[str | None] = []
        self.fallback: R | None = None  # an ``overloaded`` reply kept in case the retry gets nothing
        self.ended: set[int] = set()
        self.answered: set[int] = set()  # attempts that got any reply
        self.silent: set[int] = set()  # attempts that ended without any reply before their timeout
        self._expires: list[float] = []  # when each attempt's Zenoh query times out
        self._full: list[str] = []  # instances that answered ``overloaded``
        self.lost: set[int] = set()  # attempts whose instance's token went while their query was open
        self._lost_due: float | None = None  # when such an attempt is sent elsewhere anyway

    def remaining(self) -> float:
        """Seconds left of the whole wait (negative once it is over)."""
        return self.end - self._clock()

    def wait_s(self) -> float:
        """Seconds the transport waits for the next event before it tells ``on_event(None)``: the
        rest of the whole wait, or less while a lost instance's query is given its grace."""
        left = self.remaining()
        return left if self._lost_due is None else min(left, self._lost_due - self._clock())

    def start(self) -> Step[R]:
        """The first step: send the first attempt."""
        return self._send_next()

    def on_event(self, event: Event) -> Step[R]:
        """The step after ``event`` (None: nothing came within the wait, so give up)."""
        if event is None:
            if self._lost_due is not None and self.remaining() >= MIN_RETRY_S:
                return self._send_next()  # the lost instance's query neither answered nor ended in its grace
            return Step(done=True, reply=self.fallback)
        current = len(self.tried) - 1
        if isinstance(event, Lost):
            target = self.tried[current] if self.tried else None
            if target is not None and target == event.instance and current not in self.ended:
                # its query is still open: a draining instance (SIGTERM) still answers it, and a
                # killed one's query ends at once (the router drops its routes): re-sent on that end
                # or on an ``overloaded`` reply, not now (a re-send now had both instances schedule
                # and grant the same request on the same cores: docs/fleet.md, *Restore after a stop*)
                self.lost.add(current)
                self._lost_due = self._clock() + LOST_GRACE_S
                return Step()
            return self._send_next() if target is None or target == event.instance else Step()
        if isinstance(event, Ended):
            self._on_end(event.attempt)
            return self._send_next() if event.attempt == current else Step()
        self.answered.add(event.attempt)
        decoded = decode_reply(event.reply, self._kind)
        error = getattr(decoded, "error", None)
        retry = error is not None and error.code in RETRY_CODES
        if retry and event.attempt != current:
            # ``overloaded`` (a draining instance) to an attempt already sent again elsewhere (its
            # token went first): wait for the later attempt, which may hold the grant, and keep this
            # as the fallback in case it gets nothing (returning it lost reserved grants)
            if self.fallback is None:
                self.fallback = decoded
            return Step(done=True, reply=self.fallback) if current in self.ended else Step()
        if retry and event.attempt == current and self.fallback is None and len(self.tried) < self._limit():
            self.fallback = decoded
            instance = getattr(decoded, "instance", None)
            if instance:
                self._full.append(instance)
            return self._send_next()
        return Step(done=True, reply=decoded)

    def unreachable(self) -> bool:
        """Every attempt sent has ended without any reply before its timeout: no queryable served
        the keys asked (as opposed to an instance that was reached and did not answer in time)."""
        return bool(self.tried) and len(self.silent) == len(self.tried)

    def _on_end(self, attempt: int) -> None:
        """Attempt ``attempt`` ended; without any reply before its timeout it was ``silent``, and
        the instance it asked (if it asked one) is suspect."""
        self.ended.add(attempt)
        if attempt in self.answered or self._clock() >= self._expires[attempt] - MIN_RETRY_S:
            return
        self.silent.add(attempt)
        instance = self.tried[attempt]
        if instance is not None and self._suspect is not None:
            self._suspect(instance)

    def _limit(self) -> int:
        """Attempts allowed so far: one more once a query ended without any reply."""
        return MAX_ATTEMPTS + (1 if self.silent else 0)

    def _finished(self) -> bool:
        """No reply can come any more: a fallback is kept, or every attempt sent has ended."""
        return self.fallback is not None or len(self.ended) == len(self.tried)

    def _send_next(self) -> Step[R]:
        """Send the next attempt if one is due; else wait, or give up when nothing can come.
        After ``overloaded`` only another live instance is asked (asking the full one again
        would only add to its load); after a loss or no reply, without another known instance,
        the plant's shared key is (a newcomer may serve it)."""
        self._lost_due = None  # whatever is sent next (or not) settles a lost query's grace
        target = self._next_target()
        if target is None:
            return Step(done=True, reply=self.fallback) if self._finished() else Step()
        attempt, instance = target
        left = self.remaining()
        payload = self._payload_for(left if attempt else None)
        timeout = max(MIN_QUERY_S, left)
        self._expires.append(self._clock() + timeout)
        return Step(send=Send(attempt, instance, payload, timeout))

    def _next_target(self) -> tuple[int, str | None] | None:
        """The next attempt's number and instance (None: the shared key), or None for no more.
        After an instance key that nobody served, the shared key (once); else ``choose``; without
        another instance the shared key, twice at most, and never after ``overloaded``."""
        if len(self.tried) >= self._limit() or (self.tried and self.remaining() < MIN_RETRY_S):
            return None
        last = len(self.tried) - 1
        if self.tried and last in self.silent and self.tried[last] is not None and None not in self.tried:
            instance = None
        else:
            instance = self._choose([t for t in self.tried if t] + self._full)
            if instance is None and (self.fallback is not None or self.tried.count(None) >= 2):
                return None
        self.tried.append(instance)
        return len(self.tried) - 1, instance
