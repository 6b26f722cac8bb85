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
import threading
import time
from collections.abc import Iterable, Iterator, Sequence
from typing import Any, TypeVar

import msgspec
import zenoh

from corridor.schemas.keys import encoding_of, liveliness_key, plant_key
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
        watch = getattr(self, "_watch", None)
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


_DONE = object()  # a query's replies are complete
_WATCH_LOCK = threading.Lock()
_LOST = object()  # an instance of the plant dropped


class _InstanceWatch:
    """A liveliness subscriber on a plant's instance tokens: when one goes, every inbox being
    watched gets ``_LOST``."""

    def __init__(self, session: zenoh.Session, key: str) -> None:
        self._inboxes: set[queue.Queue[Any]] = set()
        self._lock = threading.Lock()
        self._subscriber = session.liveliness().declare_subscriber(key, self._on_token)

    def _on_token(self, sample: Any) -> None:
        if sample.kind == zenoh.SampleKind.DELETE:
            with self._lock:
                inboxes = list(self._inboxes)
            for inbox in inboxes:
                inbox.put(_LOST)

    def close(self) -> None:
        """Stop watching."""
        self._subscriber.undeclare()

    @contextlib.contextmanager
    def watching(self, inbox: queue.Queue[Any]) -> Iterator[None]:
        """Deliver ``_LOST`` to ``inbox`` while the block runs."""
        with self._lock:
            self._inboxes.add(inbox)
        try:
            yield
        finally:
            with self._lock:
                self._inboxes.discard(inbox)


class PlannerClient(_Base):
    """A blocking client. ``PlannerClient("default", connect="tcp/127.0.0.1:7447").plan(13, 19)``.

    ``plant`` names the plant to ask; ``connect``/``listen``/``mode``/``config`` configure the Zenoh
    session (or pass ``session``); ``format`` is the request format ("msgpack" or "json");
    ``timeout`` is the default time to wait for a reply in seconds.
    """

    _watch: _InstanceWatch | None = None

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

    def _get_once_more(self, name: str, kind: type[R], payload: bytes, wait: float) -> R:
        """A query sent again, once, within ``wait``, when an instance of the plant drops while
        it is in flight (its liveliness token goes: a crashed or killed instance never answers
        the queries routed to it) or when it ends without any reply."""
        with _WATCH_LOCK:  # a client may be shared by threads: one watch each
            if self._watch is None:
                self._watch = _InstanceWatch(self.session, liveliness_key(self.plant_id, "*"))
        inbox: queue.Queue[Any] = queue.Queue()
        end = time.monotonic() + wait
        sent = pending = 0
        send = True
        with self._watch.watching(inbox):
            while True:
                if send and sent < 2:
                    self.session.get(
                        self.key(name),
                        zenoh.handlers.Callback(inbox.put, lambda: inbox.put(_DONE)),
                        payload=payload,
                        encoding=self._encoding,
                        timeout=max(0.01, end - time.monotonic()),
                    )
                    sent += 1
                    pending += 1
                send = False
                try:
                    item = inbox.get(timeout=max(0.0, end - time.monotonic()))
                except queue.Empty:
                    return self._no_reply(kind, wait)
                if item is _LOST:
                    send = True  # a late reply to the first query still counts
                elif item is _DONE:
                    pending -= 1
                    if pending == 0:
                        if sent >= 2 or end - time.monotonic() < 0.05:
                            return self._no_reply(kind, wait)
                        send = True
                else:
                    return self._decode(item, kind)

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
        payload = self._plan_payload(
            start, goal, algorithm, vehicle, obstacles, timeout, use_cache, request_id, poses, spacing, vda5050
        )
        reply = self._get_once_more("plan", PlanReply, payload, self._wait(timeout, REPLY_MARGIN_S))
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
        payload = self._plan_payload(
            start, goal, algorithm, vehicle, obstacles, timeout, use_cache, request_id, poses, spacing, vda5050
        )
        reply = await self._get("plan", PlanReply, payload, self._wait(timeout, REPLY_MARGIN_S))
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
