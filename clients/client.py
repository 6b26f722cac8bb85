"""Python clients of the planning service: ``PlannerClient`` (blocking) and
``AsyncPlannerClient`` (asyncio). They need only ``eclipse-zenoh`` and ``msgspec`` (the
``corridor[client]`` extra): no numba, no planning core.

Every call returns the service's reply type (PlanReply, StationsReply, PlantSummary,
HealthReply, TelemetrySummary). Failures are replies too: ``status == "error"`` with
``error.code``; ``unknown_plant`` when no instance answers for the plant, ``timeout`` when
instances are alive but none answered in time. ``PlannerClient.plan`` sends its query once
more, within the same wait, when an instance of the plant drops (its liveliness token goes)
while the query is in flight, or when the query ends without any reply: a killed instance never
answers the queries a router had already sent it.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import os
import queue
import random
import threading
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from typing import Any, TypeVar

import msgspec
import zenoh

from corridor.schemas.keys import encoding_of, instance_key, liveliness_key, plant_key
from corridor.schemas.path_sampling import sample_parts
from corridor.schemas.wire import (
    CircleObstacle,
    ErrorInfo,
    HealthReply,
    Obstacle,
    PathColumns,
    PlanReply,
    PlanRequest,
    PlantSummary,
    PolygonObstacle,
    Pose,
    StationRef,
    StationsReply,
    Target,
    TelemetrySummary,
    Vda5050Request,
)

#: Extra seconds the client waits beyond the request's own timeout, so the service's
#: ``timeout`` reply arrives before the Zenoh query gives up.
REPLY_MARGIN_S = 1.0

R = TypeVar("R")
#: What ``plan(poses=...)`` accepts: sample the geometry here, have the service send poses, or none.
POSE_CHOICES = ("local", "sampled", "none")


def make_config(
    *,
    connect: Sequence[str] | str | None = None,
    listen: Sequence[str] | str | None = None,
    mode: str | None = None,
    config_file: str | None = None,
    multicast_scouting: bool | None = None,
    options: dict[str, Any] | None = None,
) -> zenoh.Config:
    """A zenoh.Config: the JSON5 file (``config_file``, else Zenoh's own ``ZENOH_CONFIG``
    variable), then mode (``mode``; else ``client`` when ``connect`` is given; else the file's
    mode, or ``peer`` without a file), endpoints, scouting, then ``options`` as ``{path: value}``."""
    config_file = config_file or os.environ.get("ZENOH_CONFIG") or None
    config = zenoh.Config.from_file(config_file) if config_file else zenoh.Config()
    connect = [connect] if isinstance(connect, str) else list(connect or [])
    listen = [listen] if isinstance(listen, str) else list(listen or [])
    if mode or connect or not config_file:  # a config file's own mode wins over our default
        config.insert_json5("mode", json.dumps(mode or ("client" if connect else "peer")))
    if connect:
        config.insert_json5("connect/endpoints", json.dumps(connect))
    if listen:
        config.insert_json5("listen/endpoints", json.dumps(listen))
    if multicast_scouting is not None:
        config.insert_json5("scouting/multicast/enabled", json.dumps(multicast_scouting))
    for path, value in (options or {}).items():
        config.insert_json5(path, json.dumps(value))
    return config


def as_target(value: Any) -> Target:
    """A station id (int or str), ``(x, y, theta)``, Pose, StationRef or their dict form."""
    if isinstance(value, int | str | Pose | StationRef):
        return value
    if isinstance(value, dict):
        return msgspec.convert(value, Target)  # type: ignore[arg-type]
    if isinstance(value, Sequence) and len(value) in (2, 3):
        return Pose(*(float(v) for v in value))
    raise TypeError(f"not a station id or pose: {value!r}")


def as_obstacle(value: Any) -> Obstacle:
    """A CircleObstacle, PolygonObstacle or their dict form."""
    if isinstance(value, CircleObstacle | PolygonObstacle):
        return value
    return msgspec.convert(value, Obstacle)  # type: ignore[arg-type]


class _Base:
    """Session handling, request building and reply decoding shared by both clients."""

    def __init__(
        self,
        plant: str = "default",
        *,
        connect: Sequence[str] | str | None = None,
        listen: Sequence[str] | str | None = None,
        mode: str | None = None,
        config: zenoh.Config | str | None = None,
        multicast_scouting: bool | None = None,
        timeout: float = 10.0,
        format: str = "msgpack",
        session: zenoh.Session | None = None,
    ) -> None:
        if format not in ("msgpack", "json"):
            raise ValueError(f"format={format!r}: use 'msgpack' or 'json'")
        self.plant_id = plant
        self.timeout = timeout
        self.format = format
        self._own_session = session is None
        if session is None:
            if isinstance(config, zenoh.Config):
                zconfig = config
            else:
                zconfig = make_config(
                    connect=connect,
                    listen=listen,
                    mode=mode,
                    config_file=config,
                    multicast_scouting=multicast_scouting,
                )
            session = zenoh.open(zconfig)
        self.session = session
        self._encoding = zenoh.Encoding(encoding_of(format))
        self._watch: _InstanceWatch | None = None
        self._watch_lock = threading.Lock()
        self._turn = random.randrange(1 << 16)  # where this client's round robin starts

    def _watched(self) -> _InstanceWatch:
        with self._watch_lock:  # a client may be shared by threads: one watch each
            if self._watch is None:
                self._watch = _InstanceWatch(self.session, liveliness_key(self.plant_id, "*"))
        return self._watch

    def _watch_live(self) -> list[str]:
        return self._watched().snapshot()

    def _choose(self, exclude: Sequence[str] = ()) -> str | None:
        """The next live instance of the plant in this client's round robin, not in ``exclude``;
        None when none is known (then the plant's shared key is asked)."""
        live = [i for i in self._watch_live() if i not in exclude]
        if not live:
            return None
        self._turn += 1
        return live[self._turn % len(live)]

    def _plan_selector(self, instance: str | None) -> str:
        return instance_key(self.plant_id, instance) if instance else self.key("plan")

    def key(self, name: str) -> str:
        """``corridor/<plant>/<name>``."""
        return plant_key(self.plant_id, name)

    def _encode(self, message: Any) -> bytes:
        return msgspec.json.encode(message) if self.format == "json" else msgspec.msgpack.encode(message)

    def _plan_payload(
        self,
        start: Any,
        goal: Any,
        algorithm: str,
        vehicle: str | None,
        obstacles: Iterable[Any],
        timeout: float | None,
        use_cache: bool,
        request_id: str | None,
        poses: str = "local",
        spacing: float | None = None,
        vda5050: Vda5050Request | None = None,
    ) -> bytes:
        if poses not in POSE_CHOICES:
            raise ValueError(f"poses={poses!r}: use one of {', '.join(POSE_CHOICES)}")
        request = PlanRequest(
            start=as_target(start),
            goal=as_target(goal),
            algorithm=algorithm,  # type: ignore[arg-type]
            vehicle=vehicle,
            obstacles=[as_obstacle(o) for o in obstacles],
            timeout=timeout,
            request_id=request_id,
            use_cache=use_cache,
            poses="sampled" if poses == "sampled" else "none",
            spacing=spacing if poses == "sampled" else None,
            vda5050=vda5050,
        )
        return self._encode(request)

    def _wait(self, timeout: float | None, margin: float = 0.0) -> float:
        return (timeout if timeout is not None else self.timeout) + margin

    def _selector(self, name: str, instance: str | None = None) -> str:
        # payload-less queries say which format (and which instance) they want in the selector
        parameters = [f"instance={instance}"] if instance else []
        if self.format == "json":
            parameters.append("format=json")
        return self.key(name) + ("?" + ";".join(parameters) if parameters else "")

    @staticmethod
    def _target(instance: str | None) -> Any:
        # asking one instance: every queryable must see the query, the others stay silent
        return zenoh.QueryTarget.ALL if instance else zenoh.QueryTarget.DEFAULT

    def _no_instance_reply(self, kind: type[R], instance: str, waited: float) -> R:
        info = ErrorInfo(
            code="timeout",
            field="instance",
            message=f"instance {instance!r} of plant {self.plant_id!r} did not answer within {waited:.1f} s "
            f"(live instances: {', '.join(self.instances()) or 'none'})",
        )
        return kind(status="error", error=info)  # type: ignore[call-arg]

    @staticmethod
    def _decode(reply: Any, kind: type[R]) -> R:
        if reply.ok is None:
            message = reply.err.payload.to_bytes().decode("utf-8", "replace")
            return kind(status="error", error=ErrorInfo(code="internal", message=message))  # type: ignore[call-arg]
        sample = reply.ok
        data = sample.payload.to_bytes()
        encoding = str(sample.encoding) if sample.encoding is not None else ""
        try:
            if "json" in encoding:
                return msgspec.json.decode(data, type=kind)
            return msgspec.msgpack.decode(data, type=kind)
        except (msgspec.DecodeError, msgspec.ValidationError) as exc:
            info = ErrorInfo(code="internal", message=f"undecodable {kind.__name__} reply: {exc}")
            return kind(status="error", error=info)  # type: ignore[call-arg]

    def _no_reply(self, kind: type[R], waited: float) -> R:
        instances = self.instances()
        if not instances:
            info = ErrorInfo(
                code="unknown_plant",
                field="plant",
                message=f"no running instance serves plant {self.plant_id!r} (no liveliness token "
                f"on {self.key('service/*')})",
            )
        else:
            info = ErrorInfo(
                code="timeout",
                field="timeout",
                message=f"no reply within {waited:.1f} s from {len(instances)} live instance(s) "
                f"of plant {self.plant_id!r}",
            )
        return kind(status="error", error=info)  # type: ignore[call-arg]

    def instances(self) -> list[str]:
        """Instance ids with a live token for this plant (``corridor/<plant>/service/<id>``)."""
        prefix = self.key("service/")
        found = []
        for reply in self.session.liveliness().get(liveliness_key(self.plant_id, "*"), timeout=1.0):
            if reply.ok is not None:
                found.append(str(reply.ok.key_expr)[len(prefix) :])
        return sorted(found)

    def close(self) -> None:
        """Close the session if this client opened it."""
        watch = self._watch
        if watch is not None:
            watch.close()
            self._watch = None
        if self._own_session and self.session is not None:
            self.session.close()
        self.session = None  # type: ignore[assignment]


def with_sampled_poses(reply: PlanReply, spacing: float | None = None) -> PlanReply:
    """``reply`` with its path sampled from the parts' geometry at ``spacing`` (default: the
    planner's spacing, which gives the planner's own poses) and the parts' pose ranges set."""
    if reply.status != "ok" or not reply.parts or any(p.geometry is None for p in reply.parts):
        return reply
    at = spacing if spacing is not None else reply.spacing
    rows, ranges = sample_parts(reply.parts, at)
    path = PathColumns(
        x=[r[0] for r in rows],
        y=[r[1] for r in rows],
        theta=[r[2] for r in rows],
        gear=[int(r[3]) for r in rows],
        spacing=float(at),
    )
    parts = [msgspec.structs.replace(p, start=a, end=b) for p, (a, b) in zip(reply.parts, ranges, strict=True)]
    return msgspec.structs.replace(reply, path=path, parts=parts)



class _Done:
    """The query sent as attempt ``attempt`` ended (all its replies, if any, came before)."""

    __slots__ = ("attempt",)

    def __init__(self, attempt: int) -> None:
        self.attempt = attempt


class _Lost:
    """The liveliness token of ``instance`` went (it stopped, crashed or was killed)."""

    __slots__ = ("instance",)

    def __init__(self, instance: str) -> None:
        self.instance = instance


class _Reply:
    """A reply to attempt ``attempt``."""

    __slots__ = ("attempt", "reply")

    def __init__(self, attempt: int, reply: Any) -> None:
        self.attempt, self.reply = attempt, reply


class _InstanceWatch:
    """A liveliness subscriber on a plant's instance tokens, seeded by one liveliness get: keeps
    the set of live instances, and when one goes, every inbox being watched gets
    ``_Lost(instance)``. (Not ``history=True``: with eclipse-zenoh 1.10.2 a client-mode session
    that holds such a subscriber gets no replies to its later liveliness gets.)"""

    def __init__(self, session: zenoh.Session, key: str) -> None:
        self._prefix = key[: -1] if key.endswith("*") else key
        self._inboxes: set[Any] = set()
        self._lock = threading.Lock()
        self.live: set[str] = set()
        self._gone: set[str] = set()  # tokens that went while the seeding get ran
        self._subscriber = session.liveliness().declare_subscriber(key, self._on_token)
        for reply in session.liveliness().get(key, timeout=1.0):
            if reply.ok is not None:
                instance = str(reply.ok.key_expr)[len(self._prefix) :]
                with self._lock:
                    if instance not in self._gone:
                        self.live.add(instance)

    def _on_token(self, sample: Any) -> None:
        instance = str(sample.key_expr)[len(self._prefix) :]
        if sample.kind == zenoh.SampleKind.DELETE:
            with self._lock:
                self.live.discard(instance)
                self._gone.add(instance)
                inboxes = list(self._inboxes)
            for inbox in inboxes:
                inbox.put(_Lost(instance))
        else:
            with self._lock:
                self.live.add(instance)
                self._gone.discard(instance)

    def snapshot(self) -> list[str]:
        """The live instances, sorted."""
        with self._lock:
            return sorted(self.live)

    def close(self) -> None:
        """Stop watching."""
        self._subscriber.undeclare()

    @contextlib.contextmanager
    def watching(self, inbox: Any) -> Iterator[None]:
        """Deliver ``_Lost`` to ``inbox`` (anything with ``put``) while the block runs."""
        with self._lock:
            self._inboxes.add(inbox)
        try:
            yield
        finally:
            with self._lock:
                self._inboxes.discard(inbox)


#: A reply worth asking another instance about instead (the instance is full or shutting down).
RETRY_CODES = frozenset({"overloaded"})
#: Time a retry needs at least to be worth sending (seconds).
MIN_RETRY_S = 0.05


class _Attempts:
    """The send-and-retry decisions of one plan request, shared by both clients (docs/service.md,
    *Several instances*): the first query goes to one live instance's own key (round robin over
    the live tokens, from a random place per client), and it is sent **once more, to another
    instance**, within the same wait, when the first answers ``overloaded``, when the instance it
    went to drops (its token goes) or when it ends without a reply. Without any known instance the
    query goes to the plant's shared key (the router picks). The first real reply wins; a late
    reply to the first attempt still counts."""

    def __init__(self, client: _Base, wait: float) -> None:
        self.client = client
        self.end = time.monotonic() + wait
        self.tried: list[str | None] = []
        self.fallback: Any = None  # an ``overloaded`` reply kept in case the retry gets nothing
        self.ended: set[int] = set()

    def finished(self) -> bool:
        """No reply can come any more: a fallback is kept, or every attempt sent has ended."""
        return self.fallback is not None or len(self.ended) == len(self.tried)

    def remaining(self) -> float:
        return self.end - time.monotonic()

    def next_target(self) -> tuple[int, str | None] | None:
        """(attempt, instance or None for the shared key) to send now, or None: no more sends.
        After ``overloaded`` only another live instance is asked (asking the full one again
        would only add to its load); after a loss or no reply, without another known instance,
        the plant's shared key is (a newcomer may serve it)."""
        if len(self.tried) >= 2 or (self.tried and self.remaining() < MIN_RETRY_S):
            return None
        instance = self.client._choose(exclude=[t for t in self.tried if t])
        if instance is None and self.fallback is not None:
            return None
        self.tried.append(instance)
        return len(self.tried) - 1, instance

    def on_item(self, item: Any, kind: type[R]) -> tuple[str, Any]:
        """What to do with an inbox item: ("send", None) to send the next attempt, ("wait", None),
        or ("return", reply)."""
        current = len(self.tried) - 1
        if isinstance(item, _Lost):
            target = self.tried[current] if self.tried else None
            if target is None or target == item.instance:
                return ("send", None)
            return ("wait", None)
        if isinstance(item, _Done):
            self.ended.add(item.attempt)
            if item.attempt == current:
                return ("send", None)
            return ("wait", None)
        decoded = self.client._decode(item.reply, kind)
        error = getattr(decoded, "error", None)
        if error is not None and error.code in RETRY_CODES and item.attempt == current and len(self.tried) < 2:
            self.fallback = decoded
            return ("send", None)
        return ("return", decoded)

    def give_up(self, kind: type[R], wait: float) -> R:
        """The reply when no attempt brought a usable one."""
        return self.fallback if self.fallback is not None else self.client._no_reply(kind, wait)


class _LoopInbox:
    """An inbox whose ``put`` (from any thread) lands in an asyncio queue of ``loop``."""

    def __init__(self, loop: asyncio.AbstractEventLoop, items: asyncio.Queue[Any]) -> None:
        self._loop, self._items = loop, items

    def put(self, item: Any) -> None:
        with contextlib.suppress(RuntimeError):  # the loop closed
            self._loop.call_soon_threadsafe(self._items.put_nowait, item)


class PlannerClient(_Base):
    """A blocking client. ``PlannerClient("default", connect="tcp/127.0.0.1:7447").plan(13, 19)``.

    ``plant`` names the plant to ask; ``connect``/``listen``/``mode``/``config`` configure the Zenoh
    session (or pass ``session``); ``format`` is the request format ("msgpack" or "json");
    ``timeout`` is the default time to wait for a reply in seconds.
    """

    def _get(
        self, name: str, kind: type[R], payload: bytes | None, wait: float, instance: str | None = None
    ) -> R:
        selector = self.key(name) if payload is not None else self._selector(name, instance)
        replies = self.session.get(
            selector,
            payload=payload,
            encoding=self._encoding if payload is not None else None,
            target=self._target(instance),
            timeout=wait,
        )
        for reply in replies:
            decoded = self._decode(reply, kind)
            if instance and getattr(decoded, "instance", instance) != instance:
                continue  # an instance that does not read the parameter
            return decoded
        return self._no_instance_reply(kind, instance, wait) if instance else self._no_reply(kind, wait)

    def _plan_query(self, payload_for: Callable[[float | None], bytes], kind: type[R], wait: float) -> R:
        """A plan query with one retry on another instance (``_Attempts``), within ``wait``."""
        watch = self._watched()
        inbox: queue.Queue[Any] = queue.Queue()
        attempts = _Attempts(self, wait)
        with watch.watching(inbox):
            action = "send"
            while True:
                if action == "send":
                    target = attempts.next_target()
                    if target is None:
                        if attempts.finished():
                            return attempts.give_up(kind, wait)
                    else:
                        attempt, instance = target
                        left = attempts.remaining()
                        self.session.get(
                            self._plan_selector(instance),
                            zenoh.handlers.Callback(
                                lambda r, a=attempt: inbox.put(_Reply(a, r)), lambda a=attempt: inbox.put(_Done(a))
                            ),
                            payload=payload_for(left if attempt else None),
                            encoding=self._encoding,
                            timeout=max(0.01, left),
                        )
                try:
                    item = inbox.get(timeout=max(0.0, attempts.remaining()))
                except queue.Empty:
                    return attempts.give_up(kind, wait)
                action, reply = attempts.on_item(item, kind)
                if action == "return":
                    return reply

    def plan(
        self,
        start: Any,
        goal: Any,
        *,
        algorithm: str = "roadmap",
        vehicle: str | None = None,
        obstacles: Iterable[Any] = (),
        timeout: float | None = None,
        use_cache: bool = True,
        request_id: str | None = None,
        poses: str = "local",
        spacing: float | None = None,
        vda5050: Vda5050Request | None = None,
    ) -> PlanReply:
        """Plan from ``start`` to ``goal`` (station ids or ``(x, y, theta)`` poses). ``poses``:
        "local" (default: the reply carries geometry only and this client samples it, at
        ``spacing`` or the planner's), "sampled" (the service sends them) or "none"; ``vda5050``
        asks for the plan as a VDA 5050 order too (``reply.vda5050_order``)."""
        def payload_for(left: float | None) -> bytes:
            # a retry carries the time still left as its timeout (less the client's margin)
            own = timeout if left is None else max(MIN_RETRY_S, left - REPLY_MARGIN_S)
            return self._plan_payload(
                start, goal, algorithm, vehicle, obstacles, own, use_cache, request_id, poses, spacing, vda5050
            )

        reply = self._plan_query(payload_for, PlanReply, self._wait(timeout, REPLY_MARGIN_S))
        return with_sampled_poses(reply, spacing) if poses == "local" else reply

    def stations(self) -> StationsReply:
        """The plant's stations and docking poses."""
        return self._get("stations", StationsReply, None, self._wait(None))

    def plant(self) -> PlantSummary:
        """The plant summary and version hash."""
        return self._get("plant", PlantSummary, None, self._wait(None))

    def health(self, timeout: float | None = None, instance: str | None = None) -> HealthReply:
        """Health of the instance that answers, or of instance ``instance`` only."""
        return self._get("health", HealthReply, None, self._wait(timeout), instance)

    def telemetry(self, instance: str | None = None) -> TelemetrySummary:
        """Aggregated timing and cache statistics of the instance that answers (or of ``instance``)."""
        return self._get("telemetry", TelemetrySummary, None, self._wait(None), instance)

    def __enter__(self) -> PlannerClient:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()


class AsyncPlannerClient(_Base):
    """The asyncio client: the same calls as PlannerClient, as coroutines. Replies arrive on
    Zenoh's threads and resolve futures on the running loop; no thread per request."""

    async def _get(
        self, name: str, kind: type[R], payload: bytes | None, wait: float, instance: str | None = None
    ) -> R:
        loop = asyncio.get_running_loop()
        done: asyncio.Future[list[Any]] = loop.create_future()
        replies: list[Any] = []

        def on_reply(reply: Any) -> None:
            replies.append(reply)

        def on_done() -> None:
            loop.call_soon_threadsafe(lambda: done.done() or done.set_result(replies))

        selector = self.key(name) if payload is not None else self._selector(name, instance)
        self.session.get(
            selector,
            zenoh.handlers.Callback(on_reply, on_done, indirect=False),
            payload=payload,
            encoding=self._encoding if payload is not None else None,
            target=self._target(instance),
            timeout=wait,
        )
        for reply in await done:
            decoded = self._decode(reply, kind)
            if not instance or getattr(decoded, "instance", instance) == instance:
                return decoded
        if instance:
            return await asyncio.to_thread(self._no_instance_reply, kind, instance, wait)
        return await asyncio.to_thread(self._no_reply, kind, wait)

    async def _plan_query(self, payload_for: Callable[[float | None], bytes], kind: type[R], wait: float) -> R:
        """The async form of ``PlannerClient._plan_query``: replies, ends and instance losses
        arrive on Zenoh's threads and are handed to the loop."""
        loop = asyncio.get_running_loop()
        watch = self._watch or await asyncio.to_thread(self._watched)  # declaring blocks: once, off the loop
        items: asyncio.Queue[Any] = asyncio.Queue()
        inbox = _LoopInbox(loop, items)
        attempts = _Attempts(self, wait)
        with watch.watching(inbox):
            action = "send"
            while True:
                if action == "send":
                    target = attempts.next_target()
                    if target is None:
                        if attempts.finished():
                            return await asyncio.to_thread(attempts.give_up, kind, wait)
                    else:
                        attempt, instance = target
                        left = attempts.remaining()
                        self.session.get(
                            self._plan_selector(instance),
                            zenoh.handlers.Callback(
                                lambda r, a=attempt: inbox.put(_Reply(a, r)),
                                lambda a=attempt: inbox.put(_Done(a)),
                                indirect=False,
                            ),
                            payload=payload_for(left if attempt else None),
                            encoding=self._encoding,
                            timeout=max(0.01, left),
                        )
                try:
                    item = await asyncio.wait_for(items.get(), timeout=max(0.0, attempts.remaining()))
                except TimeoutError:
                    return await asyncio.to_thread(attempts.give_up, kind, wait)
                action, reply = attempts.on_item(item, kind)
                if action == "return":
                    return reply

    async def plan(
        self,
        start: Any,
        goal: Any,
        *,
        algorithm: str = "roadmap",
        vehicle: str | None = None,
        obstacles: Iterable[Any] = (),
        timeout: float | None = None,
        use_cache: bool = True,
        request_id: str | None = None,
        poses: str = "local",
        spacing: float | None = None,
        vda5050: Vda5050Request | None = None,
    ) -> PlanReply:
        """Plan from ``start`` to ``goal`` (station ids or ``(x, y, theta)`` poses). ``poses``:
        "local" (default: the reply carries geometry only and this client samples it, at
        ``spacing`` or the planner's), "sampled" (the service sends them) or "none"; ``vda5050``
        asks for the plan as a VDA 5050 order too (``reply.vda5050_order``)."""
        def payload_for(left: float | None) -> bytes:
            own = timeout if left is None else max(MIN_RETRY_S, left - REPLY_MARGIN_S)
            return self._plan_payload(
                start, goal, algorithm, vehicle, obstacles, own, use_cache, request_id, poses, spacing, vda5050
            )

        reply = await self._plan_query(payload_for, PlanReply, self._wait(timeout, REPLY_MARGIN_S))
        return with_sampled_poses(reply, spacing) if poses == "local" else reply

    async def stations(self) -> StationsReply:
        """The plant's stations and docking poses."""
        return await self._get("stations", StationsReply, None, self._wait(None))

    async def plant(self) -> PlantSummary:
        """The plant summary and version hash."""
        return await self._get("plant", PlantSummary, None, self._wait(None))

    async def health(self, timeout: float | None = None, instance: str | None = None) -> HealthReply:
        """Health of the instance that answers, or of instance ``instance`` only."""
        return await self._get("health", HealthReply, None, self._wait(timeout), instance)

    async def telemetry(self, instance: str | None = None) -> TelemetrySummary:
        """Aggregated timing and cache statistics of the instance that answers (or of ``instance``)."""
        return await self._get("telemetry", TelemetrySummary, None, self._wait(None), instance)

    async def __aenter__(self) -> AsyncPlannerClient:
        return self

    async def __aexit__(self, *_exc: object) -> None:
        self.close()
