"""Python clients of the planning service: ``PlannerClient`` (blocking) and
``AsyncPlannerClient`` (asyncio). They need only ``eclipse-zenoh`` and ``msgspec`` (the
``corridor-client`` distribution, ``packaging/client``): no numba, no planning core.

Every call returns the service's reply type (PlanReply, StationsReply, PlantSummary,
HealthReply, TelemetrySummary). Failures are replies too: ``status == "error"`` with
``error.code`` (or, with ``raise_errors=True``, a ``PlanError`` raised; ``raise_for_status(reply)``
does the same for one reply); ``unknown_plant`` when no instance answers for the plant (no liveliness token),
``timeout`` when an instance was reached but did not answer in time, ``unreachable`` when the
session has no Zenoh router or peer, or when every plan query ended without any reply (tokens
with nothing behind them). ``plan`` sends its query once more, within the same wait, when an
instance of the plant drops (its liveliness token goes) while the query is in flight, or when
the query ends without any reply (a killed instance never answers the queries a router had
already sent it; a forged token has nothing behind it): then to the plant's shared key, and
the silent instance is skipped for a while.

Both clients are thin transports over the same pieces: ``PlanCall`` (the plan options and the
request they make), ``PlanAttempts`` (which instance to ask, when to ask another, what a reply
means; no I/O) and ``ClientBase`` (the session, keys and queries). The blocking client waits on a
queue, the asyncio one on the loop.
"""

from __future__ import annotations

import asyncio
import contextlib
import queue
from collections.abc import Iterable
from typing import Any, TypeVar, Unpack

import zenoh

from corridor.schemas.fleet import FleetState, StateApplied
from corridor.schemas.wire import HealthReply, PlanReply, PlantSummary, StationsReply, TelemetrySummary

from .attempts import MIN_RETRY_S, REPLY_MARGIN_S, RETRY_CODES, Event
from .errors import PlanError, raise_for_status
from .fleet import held_states as _held_states
from .fleet import new_state as _new_state
from .fleet import publish_state as _publish_state
from .plan_call import (
    POSE_CHOICES,
    ObstacleLike,
    PlanCall,
    PlanOptions,
    TargetLike,
    as_obstacle,
    as_target,
    with_sampled_poses,
)
from .replies import first_answer
from .session import ClientBase, make_config

__all__ = [
    "MIN_RETRY_S",
    "POSE_CHOICES",
    "REPLY_MARGIN_S",
    "RETRY_CODES",
    "AsyncPlannerClient",
    "PlanCall",
    "PlanError",
    "PlanOptions",
    "PlannerClient",
    "TargetLike",
    "as_obstacle",
    "as_target",
    "make_config",
    "raise_for_status",
    "with_sampled_poses",
]

R = TypeVar("R")


class PlannerClient(ClientBase):
    """A blocking client. ``PlannerClient("default", connect="tcp/127.0.0.1:7447").plan(13, 19)``.

    ``plant`` names the plant to ask; ``connect``/``listen``/``mode``/``config`` configure the Zenoh
    session (or pass ``session``); ``format`` is the request format ("msgpack" or "json");
    ``timeout`` is the default time to wait for a reply in seconds; ``raise_errors=True`` raises
    every error reply as a ``PlanError`` instead of returning it.
    """

    def _get(self, name: str, kind: type[R], wait: float, instance: str | None = None) -> R:
        answer = first_answer(self._ask(name, wait, instance), kind, instance)
        return self._checked(answer if answer is not None else self._unanswered(kind, instance, wait))

    def _plan_query(self, call: PlanCall) -> PlanReply:
        """Drive the call's ``PlanAttempts`` from a queue: the reply, or the error reply when no
        usable one came."""
        inbox: queue.Queue[Event] = queue.Queue()
        with self._watched().watching(inbox):
            attempts = self._plan_attempts(call)
            step = attempts.start()
            while not step.done:
                if step.send is not None:
                    self._send_plan(step.send, inbox)
                try:
                    event = inbox.get(timeout=max(0.0, attempts.wait_s()))
                except queue.Empty:
                    event = None
                step = attempts.on_event(event)
        if step.reply is not None:
            return step.reply
        return self._plan_unanswered(attempts, call.wait(self.timeout))

    def plan(self, start: TargetLike, goal: TargetLike, **options: Unpack[PlanOptions]) -> PlanReply:
        """Plan from ``start`` to ``goal`` (station ids or ``(x, y, theta)`` poses); ``options``
        are ``PlanCall``'s: ``algorithm``, ``vehicle``, ``obstacles``, ``timeout``, ``use_cache``,
        ``request_id``, ``poses`` ("local", the default: the reply carries geometry only and this
        client samples it, at ``spacing`` or the planner's; "sampled": the service sends them;
        "none"), ``spacing`` and ``vda5050`` (the plan as a VDA 5050 order too: a
        ``Vda5050Request`` or a dict of its fields)."""
        call = PlanCall(start=start, goal=goal, **options)
        return self._checked(call.finish(self._plan_query(call)))

    def stations(self) -> StationsReply:
        """The plant's stations and docking poses."""
        return self._get("stations", StationsReply, self._wait(None))

    def plant(self) -> PlantSummary:
        """The plant summary and version hash."""
        return self._get("plant", PlantSummary, self._wait(None))

    def health(self, timeout: float | None = None, instance: str | None = None) -> HealthReply:
        """Health of the instance that answers, or of instance ``instance`` only."""
        return self._get("health", HealthReply, self._wait(timeout), instance)

    def telemetry(self, instance: str | None = None) -> TelemetrySummary:
        """Aggregated timing and cache statistics of the instance that answers (or of ``instance``)."""
        return self._get("telemetry", TelemetrySummary, self._wait(None), instance)

    def new_state(
        self, blocked_zones: Iterable[str] = (), obstacles: Iterable[ObstacleLike] = (), note: str = "",
        reset: bool = False,
    ) -> FleetState:
        """A FleetState of this client's plant, ordered after every earlier one (``fleet.new_state``)."""
        return _new_state(self.plant_id, blocked_zones, obstacles, note, reset)

    def publish_state(
        self, state: FleetState, *, wait: float = 2.0, expect: Iterable[str] | None = None
    ) -> tuple[float, dict[str, StateApplied]]:
        """Publish ``state`` to every instance of the plant and collect their acknowledgements for
        up to ``wait`` s (or until every instance in ``expect``, default the live ones, answered):
        the time of the put and the acknowledgements by instance (``docs/fleet.md``)."""
        return _publish_state(self.session, self._own_state(state), wait=wait, expect=expect)

    def held_states(self, timeout: float = 2.0) -> list[FleetState]:
        """The fleet state each instance of the plant holds (instances holding none do not answer)."""
        return _held_states(self.session, self.plant_id, timeout)

    def __enter__(self) -> PlannerClient:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()


class _LoopInbox:
    """An inbox whose ``put`` (from any thread) lands in an asyncio queue of ``loop``."""

    def __init__(self, loop: asyncio.AbstractEventLoop, items: asyncio.Queue[Event]) -> None:
        self._loop, self._items = loop, items

    def put(self, item: Event) -> None:
        with contextlib.suppress(RuntimeError):  # the loop closed
            self._loop.call_soon_threadsafe(self._items.put_nowait, item)


class AsyncPlannerClient(ClientBase):
    """The asyncio client: the same calls as PlannerClient, as coroutines. Replies arrive on
    Zenoh's threads and resolve futures on the running loop; no thread per request."""

    async def _get(self, name: str, kind: type[R], wait: float, instance: str | None = None) -> R:
        loop = asyncio.get_running_loop()
        done: asyncio.Future[list[Any]] = loop.create_future()
        replies: list[Any] = []

        def resolve() -> None:
            if not done.done():
                done.set_result(replies)

        def on_done() -> None:
            loop.call_soon_threadsafe(resolve)

        self._ask(name, wait, instance, zenoh.handlers.Callback(replies.append, on_done, indirect=False))
        answer = first_answer(await done, kind, instance)
        if answer is None:
            answer = await asyncio.to_thread(self._unanswered, kind, instance, wait)
        return self._checked(answer)

    async def _plan_query(self, call: PlanCall) -> PlanReply:
        """Drive the call's ``PlanAttempts`` from the loop: replies, ends and instance losses arrive
        on Zenoh's threads and are handed to the loop. The reply, or the error reply when no usable
        one came (built off the loop: it looks up the live instances)."""
        loop = asyncio.get_running_loop()
        watch = self._watch or await asyncio.to_thread(self._watched)  # declaring blocks: once, off the loop
        items: asyncio.Queue[Event] = asyncio.Queue()
        inbox = _LoopInbox(loop, items)
        with watch.watching(inbox):
            attempts = self._plan_attempts(call)
            step = attempts.start()
            while not step.done:
                if step.send is not None:
                    self._send_plan(step.send, inbox, indirect=False)
                try:
                    event = await asyncio.wait_for(items.get(), timeout=max(0.0, attempts.wait_s()))
                except TimeoutError:
                    event = None
                step = attempts.on_event(event)
        if step.reply is not None:
            return step.reply
        return await asyncio.to_thread(self._plan_unanswered, attempts, call.wait(self.timeout))

    async def plan(self, start: TargetLike, goal: TargetLike, **options: Unpack[PlanOptions]) -> PlanReply:
        """Plan from ``start`` to ``goal``: ``PlannerClient.plan``, as a coroutine."""
        call = PlanCall(start=start, goal=goal, **options)
        return self._checked(call.finish(await self._plan_query(call)))

    async def stations(self) -> StationsReply:
        """The plant's stations and docking poses."""
        return await self._get("stations", StationsReply, self._wait(None))

    async def plant(self) -> PlantSummary:
        """The plant summary and version hash."""
        return await self._get("plant", PlantSummary, self._wait(None))

    async def health(self, timeout: float | None = None, instance: str | None = None) -> HealthReply:
        """Health of the instance that answers, or of instance ``instance`` only."""
        return await self._get("health", HealthReply, self._wait(timeout), instance)

    async def telemetry(self, instance: str | None = None) -> TelemetrySummary:
        """Aggregated timing and cache statistics of the instance that answers (or of ``instance``)."""
        return await self._get("telemetry", TelemetrySummary, self._wait(None), instance)

    def new_state(
        self, blocked_zones: Iterable[str] = (), obstacles: Iterable[ObstacleLike] = (), note: str = "",
        reset: bool = False,
    ) -> FleetState:
        """A FleetState of this client's plant, ordered after every earlier one (``fleet.new_state``)."""
        return _new_state(self.plant_id, blocked_zones, obstacles, note, reset)

    async def publish_state(
        self, state: FleetState, *, wait: float = 2.0, expect: Iterable[str] | None = None
    ) -> tuple[float, dict[str, StateApplied]]:
        """``PlannerClient.publish_state``, as a coroutine (the waiting runs off the loop)."""
        own = self._own_state(state)
        return await asyncio.to_thread(_publish_state, self.session, own, wait=wait, expect=expect)

    async def held_states(self, timeout: float = 2.0) -> list[FleetState]:
        """``PlannerClient.held_states``, as a coroutine."""
        return await asyncio.to_thread(_held_states, self.session, self.plant_id, timeout)

    async def __aenter__(self) -> AsyncPlannerClient:
        return self

    async def __aexit__(self, *_exc: object) -> None:
        self.close()
