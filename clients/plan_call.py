"""One ``plan`` call of a client, without any I/O: its options (declared once, for the blocking
and the asyncio client), the ``PlanRequest`` each attempt sends, and the reply the caller gets
(sampled here when the poses are ``local``)."""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal, TypedDict

import msgspec

from corridor.schemas.path_sampling import sample_parts
from corridor.schemas.wire import (
    Algorithm,
    CircleObstacle,
    Obstacle,
    PathColumns,
    PlanReply,
    PlanRequest,
    PolygonObstacle,
    Pose,
    StationRef,
    Target,
    Vda5050Request,
    Vda5050State,
)

from .attempts import MIN_RETRY_S, REPLY_MARGIN_S

#: What ``plan(poses=...)`` accepts: sample the geometry here, have the service send poses, or none.
PoseChoice = Literal["local", "sampled", "none"]
POSE_CHOICES: tuple[PoseChoice, ...] = ("local", "sampled", "none")

#: What ``plan`` takes as ``start`` / ``goal``: a station id (``13``, ``"13"``, ``"A7"``), a pose
#: ``(x, y)`` / ``(x, y, theta)`` (metres, radians, plant frame), a wire ``Pose`` / ``StationRef``,
#: or their dict form (``{"x": 1.0, "y": 2.0}``, ``{"kind": "station", "id": 13}``).
TargetLike = int | str | tuple[float, float] | tuple[float, float, float] | Sequence[float] | Pose | StationRef | (
    Mapping[str, Any]
)
#: What ``obstacles`` holds: the wire Structs or their dict form.
ObstacleLike = CircleObstacle | PolygonObstacle | Mapping[str, Any]
#: What ``vda5050`` takes: the wire Struct or its dict form (``{"version": "3.0.0", "order_id": "o1"}``).
Vda5050Like = Vda5050Request | Mapping[str, Any]


class PlanOptions(TypedDict, total=False):
    """The keyword options of ``plan`` (the fields of ``PlanCall`` after ``start`` and ``goal``)."""

    algorithm: Algorithm
    vehicle: str | None
    profile: str | None
    depart_at: float | None
    reserve: bool
    obstacles: Iterable[ObstacleLike]
    timeout: float | None
    use_cache: bool
    request_id: str | None
    poses: PoseChoice
    spacing: float | None
    vda5050: Vda5050Like | None


def as_target(value: Any) -> Target:
    """A station id (int or str), ``(x, y, theta)``, Pose, StationRef or their dict form (and, as
    a start, a Vda5050State: a vehicle's VDA 5050 state)."""
    if isinstance(value, int | str | Pose | StationRef | Vda5050State):
        return value
    if isinstance(value, Mapping):
        tagged = dict(value) if "kind" in value else {"kind": "station" if "id" in value else "pose", **value}
        target: Target = msgspec.convert(tagged, Target)
        return target
    if isinstance(value, Sequence) and len(value) in (2, 3):
        return Pose(*(float(v) for v in value))
    raise TypeError(f"not a station id or pose: {value!r}")


def as_vda5050(value: Vda5050Like | None) -> Vda5050Request | None:
    """A Vda5050Request, or its dict form converted; a ValueError naming ``vda5050.<field>`` and
    the problem when a field is unknown or has the wrong type."""
    if value is None or isinstance(value, Vda5050Request):
        return value
    if not isinstance(value, Mapping):
        raise TypeError(f"vda5050={value!r}: give a Vda5050Request or a dict of its fields")
    try:
        return msgspec.convert(dict(value), Vda5050Request)
    except msgspec.ValidationError as exc:
        text = str(exc).replace("`$.", "`vda5050.").replace("`$`", "`vda5050`")
        unknown = re.fullmatch(r"Object contains unknown field `(.*)`", text)
        if unknown:
            known = ", ".join(f.name for f in msgspec.structs.fields(Vda5050Request))
            text = f"unknown field `vda5050.{unknown.group(1)}` (the fields: {known})"
        raise ValueError(f"vda5050={dict(value)!r}: {text}") from exc


def as_obstacle(value: Any) -> Obstacle:
    """A CircleObstacle, PolygonObstacle or their dict form."""
    if isinstance(value, CircleObstacle | PolygonObstacle):
        return value
    obstacle: Obstacle = msgspec.convert(value, Obstacle)
    return obstacle


@dataclass(frozen=True, kw_only=True)
class PlanCall:
    """The arguments of ``plan(start, goal, **options)``: ``start`` and ``goal`` (station ids or
    ``(x, y, theta)`` poses), then the options ``algorithm``, ``vehicle`` (the vehicle's id),
    ``profile``, ``depart_at`` and ``reserve`` (a timed plan; its poses always come sampled from
    the service, which times them), ``obstacles``,
    ``timeout`` (seconds; None: the client's), ``use_cache``, ``request_id``, ``poses`` ("local":
    the reply carries geometry only and the client samples it, at ``spacing`` or the planner's;
    "sampled": the service sends them; "none") and ``vda5050`` (the plan as a VDA 5050 order too,
    in ``reply.vda5050_order``)."""

    start: TargetLike
    goal: TargetLike
    algorithm: Algorithm = "roadmap"
    vehicle: str | None = None
    profile: str | None = None
    depart_at: float | None = None
    reserve: bool = False
    obstacles: Iterable[ObstacleLike] = ()
    timeout: float | None = None
    use_cache: bool = True
    request_id: str | None = None
    poses: PoseChoice = "local"
    spacing: float | None = None
    vda5050: Vda5050Like | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "vda5050", as_vda5050(self.vda5050))  # a bad dict fails here, before any I/O

    def wait(self, default_timeout: float) -> float:
        """Seconds the client waits for the reply: the request's timeout and ``REPLY_MARGIN_S``."""
        return (self.timeout if self.timeout is not None else default_timeout) + REPLY_MARGIN_S

    def request(self, left: float | None = None) -> PlanRequest:
        """The request of the first attempt (``left`` None), or of a retry: that carries the time
        still left as its timeout, less the client's margin."""
        if self.poses not in POSE_CHOICES:
            raise ValueError(f"poses={self.poses!r}: use one of {', '.join(POSE_CHOICES)}")
        own = self.timeout if left is None else max(MIN_RETRY_S, left - REPLY_MARGIN_S)
        sampled = self.poses == "sampled" or (self.poses == "local" and self.timed)
        return PlanRequest(
            start=as_target(self.start),
            goal=as_target(self.goal),
            algorithm=self.algorithm,
            vehicle=self.vehicle,
            profile=self.profile,
            depart_at=self.depart_at,
            reserve=self.reserve,
            obstacles=[as_obstacle(o) for o in self.obstacles],
            timeout=own,
            request_id=self.request_id,
            use_cache=self.use_cache,
            poses="sampled" if sampled else "none",
            spacing=self.spacing if sampled else None,
            vda5050=as_vda5050(self.vda5050),
        )

    @property
    def timed(self) -> bool:
        """A timed plan (``depart_at`` or ``reserve``): the service samples and times its poses."""
        return self.depart_at is not None or self.reserve

    def finish(self, reply: PlanReply) -> PlanReply:
        """The reply the caller gets: sampled here when the poses are ``local`` (and it is not timed)."""
        return with_sampled_poses(reply, self.spacing) if self.poses == "local" and not self.timed else reply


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
