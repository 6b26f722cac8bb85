"""Wire messages of the planning service (msgspec Structs, schema version ``WIRE_VERSION``).

A station-or-pose target is ``int | str | Pose | StationRef``: a bare station id (``13`` and
``"13"`` name the same station), ``{"kind": "station", "id": 13}``, or
``{"kind": "pose", "x": .., "y": .., "theta": ..}`` (metres, radians, plant frame).
"""

from __future__ import annotations

from typing import Literal

import msgspec

WIRE_VERSION = 1

Algorithm = Literal["roadmap", "waypoint", "hybrid_astar"]
ErrorCode = Literal[
    "bad_request",
    "unknown_plant",
    "unknown_station",
    "unknown_vehicle",
    "out_of_map",
    "in_collision",
    "no_path",
    "timeout",
    "overloaded",
    "internal",
]
PartKind = Literal["exit", "corridor", "hybrid_astar", "entry"]


class Pose(msgspec.Struct, tag_field="kind", tag="pose", forbid_unknown_fields=True):
    """A free pose in the plant frame."""

    x: float
    y: float
    theta: float = 0.0


class StationRef(msgspec.Struct, tag_field="kind", tag="station", forbid_unknown_fields=True):
    """A station named explicitly."""

    id: int | str


Target = int | str | Pose | StationRef


class CircleObstacle(msgspec.Struct, tag_field="type", tag="circle", forbid_unknown_fields=True):
    """A disc obstacle supplied with a request."""

    x: float
    y: float
    radius: float


class PolygonObstacle(msgspec.Struct, tag_field="type", tag="polygon", forbid_unknown_fields=True):
    """A polygon obstacle supplied with a request; ``points`` are [x, y] in the plant frame."""

    points: list[tuple[float, float]]


Obstacle = CircleObstacle | PolygonObstacle


class PlanRequest(msgspec.Struct, forbid_unknown_fields=True, omit_defaults=True):
    """A plan query on ``corridor/<plant>/plan``."""

    start: Target
    goal: Target
    algorithm: Algorithm = "roadmap"
    vehicle: str | None = None
    obstacles: list[Obstacle] = []
    timeout: float | None = None
    request_id: str | None = None
    use_cache: bool = True
    v: int = WIRE_VERSION


class PathPose(msgspec.Struct, array_like=False):
    """One pose of a path; ``direction`` is +1 forward, -1 reverse (the gear used to leave it)."""

    x: float
    y: float
    theta: float
    direction: int


class PathPart(msgspec.Struct):
    """A labelled range of poses, ``start`` inclusive to ``end`` exclusive; consecutive parts share
    no pose, and the pose at ``end - 1`` joins the pose at ``end`` continuously."""

    kind: PartKind
    start: int
    end: int
    label: str = ""


class PathMetrics(msgspec.Struct):
    """Metrics of a returned path."""

    length: float
    cusps: int
    max_curvature: float
    heading_change: float
    min_clearance: float


class LegTiming(msgspec.Struct):
    """One planned (or cached) Hybrid A* leg."""

    index: int
    label: str
    time_ms: float
    expansions: int
    status: str
    cached: bool = False


class Timing(msgspec.Struct):
    """Where the time went, in milliseconds. ``phases`` holds e.g. area_lookup, dijkstra,
    hybrid_astar, validate; ``total_ms`` is query arrival to reply for the service."""

    total_ms: float = 0.0
    queue_ms: float = 0.0
    decode_ms: float = 0.0
    encode_ms: float = 0.0
    phases: dict[str, float] = {}
    legs: list[LegTiming] = []


class ErrorInfo(msgspec.Struct):
    """A failure: machine code, human message, and the field at fault when there is one."""

    code: ErrorCode
    message: str
    field: str | None = None


class PlanReply(msgspec.Struct, omit_defaults=False):
    """The answer to a PlanRequest; also what ``corridor plan --json`` prints."""

    status: Literal["ok", "error"]
    algorithm: str = ""
    plant: str = ""
    plant_version: str = ""
    vehicle: str = ""
    error: ErrorInfo | None = None
    path: list[PathPose] = []
    parts: list[PathPart] = []
    metrics: PathMetrics | None = None
    timing: Timing = msgspec.field(default_factory=Timing)
    cache_hit: bool = False
    request_id: str | None = None
    v: int = WIRE_VERSION
