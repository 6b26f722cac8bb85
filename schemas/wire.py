"""Wire messages of the planning service (msgspec Structs, schema version ``WIRE_VERSION``).

Every message is a msgspec Struct, encoded as MessagePack (default) or JSON; see docs/wire.md.
A station-or-pose target is ``int | str | [x, y, theta] | Pose | StationRef``: a bare station id
(``13`` and ``"13"`` name the same station), ``{"kind": "station", "id": 13}``, a pose
``{"kind": "pose", "x": .., "y": .., "theta": ..}`` (metres, radians, plant frame) or the same pose
as ``[x, y, theta]``. The service also reads a pose object without ``kind`` (``service.codec``).
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Annotated, Any, Literal, get_args

import msgspec

from .json_schema import messages_schema, print_schema

WIRE_VERSION = 2

Algorithm = Literal["roadmap", "waypoint", "hybrid_astar"]
#: Every algorithm name, default first (``corridor.core.request.Algorithm`` holds the same names).
ALGORITHMS: tuple[str, ...] = get_args(Algorithm)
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
    "unreachable",
    "blocked",
]
#: Why planning found no path (``corridor.core.errors.NO_PATH_REASONS``): the goal cannot be
#: reached, a search's expansion budget or the deadline ended it, every path found touched an
#: obstacle between collision samples, or the assembled path failed validation.
NoPathReason = Literal["unreachable", "iteration_limit", "deadline", "swept_collision", "validation"]
PartKind = Literal["exit", "corridor", "hybrid_astar", "entry"]
#: Which sampled poses a plan reply carries: none (geometry only) or sampled at ``spacing``.
PoseSampling = Literal["none", "sampled"]


class Pose(msgspec.Struct, tag_field="kind", tag="pose", forbid_unknown_fields=True):
    """A free pose in the plant frame."""

    x: float
    y: float
    theta: float = 0.0


class StationRef(msgspec.Struct, tag_field="kind", tag="station", forbid_unknown_fields=True):
    """A station named explicitly."""

    id: int | str


#: ``[x, y, theta]``: a pose as a plain array (the service turns it into a Pose on decoding).
PoseArray = tuple[float, float, float]
Target = int | str | PoseArray | Pose | StationRef


class CircleObstacle(msgspec.Struct, tag_field="type", tag="circle", forbid_unknown_fields=True):
    """A disc obstacle supplied with a request."""

    x: float
    y: float
    radius: float


class PolygonObstacle(msgspec.Struct, tag_field="type", tag="polygon", forbid_unknown_fields=True):
    """A polygon obstacle supplied with a request; ``points`` are [x, y] in the plant frame."""

    points: list[tuple[float, float]]


Obstacle = CircleObstacle | PolygonObstacle


class Vda5050Release(msgspec.Struct, forbid_unknown_fields=True, omit_defaults=True):
    """How far a VDA 5050 order is released (the base; the rest is horizon): ``all``; up to the
    node with id ``value`` (``node``); up to ``value`` metres along the path (``distance``) or
    ``value`` seconds along its time profile (``time``), from the order's first node."""

    kind: Literal["all", "node", "distance", "time"] = "all"
    value: float | str | None = None


class Vda5050OrderRef(msgspec.Struct, forbid_unknown_fields=True, omit_defaults=True):
    """The order a vehicle is driving, for an update: orderId, orderUpdateId and its last base
    node (id, sequenceId, position in the plant frame when known)."""

    order_id: str
    order_update_id: Annotated[int, msgspec.Meta(ge=0, le=2**32 - 1)]
    node_id: str
    sequence_id: Annotated[int, msgspec.Meta(ge=0)]
    x: float | None = None
    y: float | None = None


class Vda5050Request(msgspec.Struct, forbid_unknown_fields=True, omit_defaults=True):
    """Ask for the plan as a VDA 5050 ``order`` too (docs/vda5050.md). ``version`` defaults to
    2.1.0 (an update: the driving order's). ``order_id`` defaults to
    ``<start>-<goal>-<8 hex>``; ``map_id`` to the plant id; ``manufacturer`` and ``serial_number`` to
    the service settings; ``header_id`` to the instance's next for the serial number. With
    ``driving_order`` (the order or last update the vehicle drives, as sent) or ``continues`` (its
    reference) the reply is the update that continues it from its last base node.
    ``node_to_node`` (m): straight chords within that distance of the path, no trajectories."""

    version: Literal["2.0.0", "2.1.0", "3.0.0"] | None = None
    order_id: str | None = None
    order_update_id: int = 0
    header_id: int | None = None
    manufacturer: str | None = None
    serial_number: str | None = None
    map_id: str | None = None
    release: Vda5050Release | None = None
    driving_order: dict[str, Any] | None = None
    continues: Vda5050OrderRef | None = None
    node_to_node: float | None = None


class Vda5050State(msgspec.Struct, tag_field="kind", tag="vda5050_state", forbid_unknown_fields=True):
    """A start given by a vehicle's VDA 5050 ``state`` message (2.x ``agvPosition``, 3.0
    ``mobileRobotPosition``, or ``lastNodeId`` of a plant node); a start object without ``kind``
    that has one of those keys is read as this too."""

    state: dict[str, Any]


class PlanRequest(msgspec.Struct, forbid_unknown_fields=True, omit_defaults=True):
    """A plan query on ``corridor/<plant>/plan``. ``vehicle`` is the vehicle's id, ``profile`` the
    vehicle profile (default: the plant's default); deprecated for one release: a ``vehicle`` that
    names a profile of the plant, with no ``profile`` and ``reserve`` false, selects that profile.
    ``depart_at`` (s since the Unix epoch, default now) asks for a timed plan (``path.t``);
    ``reserve`` (needs ``vehicle``) schedules it against the windows other vehicles hold and
    reserves what it sweeps (docs/traffic.md)."""

    start: Target | Vda5050State
    goal: Target
    algorithm: Algorithm = "roadmap"
    vehicle: str | None = None
    profile: str | None = None
    depart_at: float | None = None
    reserve: bool = False
    obstacles: list[Obstacle] = []
    timeout: float | None = None
    request_id: str | None = None
    use_cache: bool = True
    poses: PoseSampling = "none"
    spacing: float | None = None
    vda5050: Vda5050Request | None = None
    v: int = WIRE_VERSION


class PathPose(msgspec.Struct, array_like=False):
    """One pose of a path; ``direction`` is +1 forward, -1 reverse (the gear used to leave it).
    Not sent as such: ``PathColumns[i]`` gives one."""

    x: float
    y: float
    theta: float
    direction: int


class PathColumns(msgspec.Struct):
    """Sampled poses as columns of equal length: x, y (m), theta (rad, (-pi, pi]) and gear
    (+1 forward, -1 reverse: the gear used to leave the pose; the last repeats the previous),
    sampled at ``spacing`` metres (see corridor.schemas.path_sampling); ``t``: for a timed plan
    the time (s since the epoch) the vehicle is at each pose, never before ``depart_at`` and
    non-decreasing (a wait: the time it arrives there), else empty. Indexing gives PathPose."""

    x: list[float] = []
    y: list[float] = []
    theta: list[float] = []
    gear: list[int] = []
    spacing: float = 0.0
    t: list[float] = []  # timed plans: the planned time of each pose (s since the epoch), else empty

    @classmethod
    def from_poses(cls, poses: list[PathPose], spacing: float = 0.0) -> PathColumns:
        """Columns of a list of PathPose."""
        return cls(
            [p.x for p in poses], [p.y for p in poses], [p.theta for p in poses], [p.direction for p in poses], spacing
        )

    def __len__(self) -> int:
        return len(self.x)

    def __getitem__(self, i: int | slice) -> PathPose | list[PathPose]:
        if isinstance(i, slice):
            return [self[k] for k in range(*i.indices(len(self)))]  # type: ignore[misc]
        return PathPose(self.x[i], self.y[i], self.theta[i], self.gear[i])

    def __iter__(self) -> Iterator[PathPose]:
        return (PathPose(x, y, t, g) for x, y, t, g in zip(self.x, self.y, self.theta, self.gear, strict=True))

    def __eq__(self, other: object) -> bool:
        if isinstance(other, list):  # a list of PathPose, e.g. ``reply.path == []``
            return list(self) == other
        if isinstance(other, PathColumns):
            return msgspec.structs.astuple(self) == msgspec.structs.astuple(other)
        return NotImplemented

    __hash__ = None  # type: ignore[assignment]


class Motion(msgspec.Struct, array_like=True):
    """A line (``curvature`` 0) or circular arc: ``[curvature, length, gear]`` with signed curvature
    (1/m, > 0 turns left), length > 0 (m) and gear +1 forward / -1 reverse."""

    curvature: float
    length: float
    gear: int


class BezierSegment(msgspec.Struct, omit_defaults=True):
    """A fixed plant segment: its id, the plant nodes it joins, its Bezier control points [x, y]
    (plant frame, any degree >= 1), gear (-1: driven in reverse, heading = tangent + pi), arc
    length (m) and ``widths``: how far (m) the reference point may leave it to the left and right
    of the driving direction and stay collision-free (the VDA 5050 edge ``corridor``)."""

    segment: str
    from_node: int
    to_node: int
    control_points: list[tuple[float, float]]
    gear: int
    length: float = 0.0
    widths: tuple[float, float] | None = None


class PartGeometry(msgspec.Struct, omit_defaults=True):
    """What a part exactly is: ``beziers`` (exit, corridor, entry), or ``motions`` driven from
    ``start`` (x, y, theta) for a Hybrid A* leg: one per search primitive, those from index
    ``analytic_from`` on the segments of its analytic (Reeds-Shepp) shot."""

    start: tuple[float, float, float]
    motions: list[Motion] = []
    analytic_from: int | None = None
    beziers: list[BezierSegment] = []


class SpeedPiece(msgspec.Struct, array_like=True):
    """``[length, speed]``: ``length`` metres driven at ``speed`` m/s."""

    length: float
    speed: float


class PathPart(msgspec.Struct):
    """A labelled part of the path with its exact ``geometry`` and ``length`` (m). ``start``
    (inclusive) and ``end`` (exclusive) index the reply's sampled poses (both 0 without them);
    consecutive parts share no pose, the pose at ``end - 1`` joins the pose at ``end``.
    ``speeds`` is its time profile (constant-speed pieces in driving order), ``duration`` in s.
    A timed plan's ``start_t``/``end_t`` (s since the epoch): when the vehicle starts driving the
    part (after any wait before it) and when it ends it; null otherwise."""

    kind: PartKind
    start: int
    end: int
    label: str = ""
    length: float = 0.0
    geometry: PartGeometry | None = None
    duration: float = 0.0
    speeds: list[SpeedPiece] = []
    start_t: float | None = None
    end_t: float | None = None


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
    prepared: bool = False  # a prepared leg between fixed roadmap poses (searched once, reused)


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
    """A failure: machine code, human message, and the field at fault when there is one. A
    ``no_path`` or ``timeout`` of planning also says why (``reason``; the message names the leg)."""

    code: ErrorCode
    message: str
    field: str | None = None
    reason: NoPathReason | None = None


class WaitInfo(msgspec.Struct):
    """A wait of a timed plan: at sampled pose ``index`` (the pose x, y, theta), from ``start``
    (s since the epoch) for ``duration`` seconds."""

    index: int
    x: float
    y: float
    theta: float
    start: float
    duration: float


class PlanReply(msgspec.Struct, omit_defaults=False):
    """The answer to a PlanRequest; also what ``corridor plan --json`` prints. ``parts`` carry
    the exact geometry; ``path`` the sampled poses the request asked for (none by default);
    ``spacing`` is the planner's path spacing (sampling the geometry at it gives its poses);
    ``vda5050_order`` the VDA 5050 order when the request asked for one; ``vehicle`` the request's
    vehicle id (the profile's name when the request gave no id, as before ids existed), ``profile``
    the vehicle profile planned for (empty in a reply of an older service: its ``vehicle`` is the
    profile). A timed plan (request ``depart_at`` or ``reserve``) carries ``depart_at``,
    ``arrive_at`` (s since the epoch), its ``waits`` and ``path.t``; a reserved one ``reserved``
    true and the ``plan_id`` its windows are held under."""

    status: Literal["ok", "error"]
    algorithm: str = ""
    plant: str = ""
    plant_version: str = ""
    vehicle: str = ""
    error: ErrorInfo | None = None
    path: PathColumns = msgspec.field(default_factory=PathColumns)
    parts: list[PathPart] = []
    metrics: PathMetrics | None = None
    spacing: float = 0.0
    duration: float = 0.0
    vda5050_order: dict[str, Any] | None = None
    timing: Timing = msgspec.field(default_factory=Timing)
    cache_hit: bool = False
    request_id: str | None = None
    v: int = WIRE_VERSION
    shared: bool = False
    instance: str = ""
    alternative: str | None = None  # roadmap/waypoint: the fewest-manoeuvre alternative taken ("planned": none)
    depart_at: float | None = None
    arrive_at: float | None = None
    waits: list[WaitInfo] = []
    reserved: bool = False
    plan_id: str = ""
    profile: str = ""


# ---------------------------------------------------------------------------------------------
# The other queryables: stations, plant, health, telemetry. Every reply carries ``status``
# ("ok" or "error") and, on error, an ErrorInfo; none of them needs a payload.


class StationInfo(msgspec.Struct):
    """A station: its id, docking pose (plant frame), the zone it lies in and its roadmap node."""

    id: int | str
    x: float
    y: float
    theta: float
    name: str = ""
    zone: str = ""
    node: int | str | None = None


class StationsReply(msgspec.Struct, omit_defaults=False):
    """The answer on ``corridor/<plant>/stations``."""

    status: Literal["ok", "error"]
    plant: str = ""
    plant_version: str = ""
    stations: list[StationInfo] = []
    error: ErrorInfo | None = None
    instance: str = ""
    v: int = WIRE_VERSION


class VehicleInfo(msgspec.Struct):
    """A vehicle profile: footprint polygon in the vehicle frame (x forward, y left, metres,
    about the planned reference point), minimum turning radius, reverse allowed."""

    name: str
    footprint: list[tuple[float, float]]
    min_turning_radius: float
    allow_reverse: bool = True
    padding: float = 0.0


class PlantSummary(msgspec.Struct, omit_defaults=False):
    """The answer on ``corridor/<plant>/plant``: what is loaded and its version hash."""

    status: Literal["ok", "error"]
    plant: str = ""
    plant_version: str = ""
    name: str = ""
    source: str = ""
    resolution: float = 0.0
    rows: int = 0
    cols: int = 0
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0)
    width_m: float = 0.0
    height_m: float = 0.0
    vehicles: list[VehicleInfo] = []
    default_vehicle: str = ""
    stations: int = 0
    zones: int = 0
    algorithms: list[str] = []
    error: ErrorInfo | None = None
    instance: str = ""
    v: int = WIRE_VERSION


class HealthReply(msgspec.Struct, omit_defaults=False):
    """The answer on ``corridor/<plant>/health``. ``healthy`` is true while the instance accepts
    plan requests (``state`` "serving"); "draining" while it finishes in-flight work on shutdown.
    ``prepared`` turns true once every fixed goal's heuristic field is computed (until then the
    first requests towards a goal compute its field on demand)."""

    status: Literal["ok", "error"]
    healthy: bool = False
    state: Literal["starting", "serving", "draining", "stopped"] = "serving"
    plant: str = ""
    plant_version: str = ""
    instance: str = ""
    uptime_s: float = 0.0
    workers: int = 0
    queue_depth: int = 0
    queue_capacity: int = 0
    in_flight: int = 0
    prepared: bool = False
    #: the other instances this one sees serving the plant's shared plan key (their liveliness
    #: tokens), sorted: the set plain gets are shared over (docs/fleet.md)
    peers: list[str] = msgspec.field(default_factory=list)
    error: ErrorInfo | None = None
    v: int = WIRE_VERSION


class LatencyStats(msgspec.Struct):
    """Distribution of one duration in milliseconds (percentiles from a log histogram with 2 %
    relative resolution)."""

    count: int = 0
    mean_ms: float = 0.0
    p50_ms: float = 0.0
    p95_ms: float = 0.0
    p99_ms: float = 0.0
    max_ms: float = 0.0


class AlgorithmStats(msgspec.Struct):
    """Counts and latencies of the plan requests of one algorithm since the instance started.
    ``replies == hits + misses + errors``; ``hits`` includes ``shared`` (single-flight followers)."""

    algorithm: str
    replies: int = 0
    hits: int = 0
    shared: int = 0
    misses: int = 0
    errors: int = 0
    hit_ratio: float = 0.0
    errors_by_code: dict[str, int] = {}
    total: LatencyStats = msgspec.field(default_factory=LatencyStats)
    queue: LatencyStats = msgspec.field(default_factory=LatencyStats)
    plan: LatencyStats = msgspec.field(default_factory=LatencyStats)
    hit_total: LatencyStats = msgspec.field(default_factory=LatencyStats)
    miss_total: LatencyStats = msgspec.field(default_factory=LatencyStats)


class CacheUse(msgspec.Struct):
    """Size, limits and counters of one bounded cache."""

    entries: int = 0
    bytes: int = 0
    max_entries: int = 0
    max_bytes: int = 0
    hits: int = 0
    misses: int = 0
    evictions: int = 0


class ProfileCacheStats(msgspec.Struct):
    """The caches a vehicle profile keeps: heuristic fields of request goals (``fields``) and of
    the plant's fixed goals (``fixed_fields``), collision checkers per request obstacle set
    (``obstacle_sets``) and heuristic fields on those (``obstacle_fields``)."""

    vehicle: str
    fields: CacheUse = msgspec.field(default_factory=CacheUse)
    fixed_fields: CacheUse = msgspec.field(default_factory=CacheUse)
    obstacle_sets: CacheUse = msgspec.field(default_factory=CacheUse)
    obstacle_fields: CacheUse = msgspec.field(default_factory=CacheUse)


class CacheStats(CacheUse):  # the plan cache's CacheUse fields first, as on the wire
    """State of the fleet-wide plan cache and the Hybrid A* leg cache of one plant."""

    invalidations: int = 0
    leg_entries: int = 0
    leg_bytes: int = 0
    leg_hits: int = 0
    leg_misses: int = 0
    leg_max_entries: int = 0
    leg_max_bytes: int = 0
    leg_evictions: int = 0
    profiles: list[ProfileCacheStats] = []


class TelemetrySummary(msgspec.Struct, omit_defaults=False):
    """The answer on ``corridor/<plant>/telemetry``: aggregates since ``started_at`` (Unix time).
    Plan requests: ``requests == replies + in_flight`` and ``replies == hits + misses + errors``."""

    status: Literal["ok", "error"]
    plant: str = ""
    plant_version: str = ""
    instance: str = ""
    started_at: float = 0.0
    uptime_s: float = 0.0
    requests: int = 0
    replies: int = 0
    in_flight: int = 0
    hits: int = 0
    shared: int = 0
    misses: int = 0
    errors: int = 0
    hit_ratio: float = 0.0
    errors_by_code: dict[str, int] = {}
    algorithms: list[AlgorithmStats] = []
    cache: CacheStats = msgspec.field(default_factory=CacheStats)
    queries: dict[str, int] = {}
    error: ErrorInfo | None = None
    v: int = WIRE_VERSION
    shared_rejected: dict[str, int] = {}  # peers' shared plans refused, by reason (docs/fleet.md)


class RequestRecord(msgspec.Struct, omit_defaults=False):
    """One finished plan request, published on ``corridor/<plant>/telemetry/requests``.
    ``cache`` is "hit", "shared" (joined an identical in-flight request), "miss" (planned) or
    "off" (``use_cache`` false); ``error_code`` is set when ``status`` is "error"."""

    plant: str
    algorithm: str
    status: Literal["ok", "error"]
    cache: Literal["hit", "shared", "miss", "off"]
    total_ms: float
    plant_version: str = ""
    instance: str = ""
    request_id: str | None = None
    vehicle: str = ""
    start: str = ""
    goal: str = ""
    error_code: str | None = None
    queue_ms: float = 0.0
    decode_ms: float = 0.0
    encode_ms: float = 0.0
    plan_ms: float = 0.0
    phases: dict[str, float] = {}
    legs: list[LegTiming] = []
    poses: int = 0
    format: Literal["msgpack", "json"] = "msgpack"
    received_at: float = 0.0
    v: int = WIRE_VERSION


#: Message types by queryable suffix (``corridor/<plant>/<suffix>``).
REPLY_TYPES: dict[str, type] = {
    "plan": PlanReply,
    "stations": StationsReply,
    "plant": PlantSummary,
    "health": HealthReply,
    "telemetry": TelemetrySummary,
}

#: Every top-level message, in the order docs/wire.schema.json lists them.
MESSAGES: tuple[type, ...] = (
    PlanRequest,
    PlanReply,
    StationsReply,
    PlantSummary,
    HealthReply,
    TelemetrySummary,
    RequestRecord,
)


#: The untagged target objects the service also reads (``service.codec``; docs/wire.md, *Targets*):
#: an object without ``kind`` is a station when it has ``id``, else a pose.
UNTAGGED_TARGETS: dict[str, dict[str, Any]] = {
    "UntaggedPose": {
        "title": "UntaggedPose",
        "description": "A Pose without the kind tag: {x, y, theta} (theta defaults to 0).",
        "type": "object",
        "properties": {"x": {"type": "number"}, "y": {"type": "number"}, "theta": {"type": "number", "default": 0.0}},
        "required": ["x", "y"],
        "additionalProperties": False,
    },
    "UntaggedStationRef": {
        "title": "UntaggedStationRef",
        "description": "A StationRef without the kind tag: {id}.",
        "type": "object",
        "properties": {"id": {"anyOf": [{"type": "integer"}, {"type": "string"}]}},
        "required": ["id"],
        "additionalProperties": False,
    },
}

#: What ``PlanReply.vda5050_order`` holds (msgspec sees only ``dict[str, Any]``).
VDA5050_ORDER_SCHEMA: dict[str, Any] = {
    "description": (
        "The plan as a VDA 5050 order message (version 2.1.0 or 3.0.0, as PlanRequest.vda5050.version "
        "asked): orderId, orderUpdateId, headerId, timestamp, version, manufacturer, serialNumber, nodes, "
        "edges (camelCase, as the VDA 5050 order.schema JSON Schema of that version defines them; "
        "docs/vda5050.md). Null when the request asked for none."
    ),
    "anyOf": [
        {
            "type": "object",
            "required": ["headerId", "timestamp", "version", "manufacturer", "serialNumber", "orderId",
                         "orderUpdateId", "nodes", "edges"],
            "properties": {"nodes": {"type": "array"}, "edges": {"type": "array"}, "orderId": {"type": "string"},
                           "version": {"type": "string"}},
        },
        {"type": "null"},
    ],
    "default": None,
}


def wire_json_schema() -> dict:
    """The JSON Schema of every wire message (written to docs/wire.schema.json), with the
    untagged target objects docs/wire.md documents and the shape of ``vda5050_order``."""
    about = "Messages of the corridor planning service (MessagePack or JSON); see docs/wire.md."
    schema = messages_schema(MESSAGES, f"corridor wire messages, version {WIRE_VERSION}", about)
    defs = schema["$defs"]
    defs.update(UNTAGGED_TARGETS)
    for name in ("start", "goal"):
        forms = defs["PlanRequest"]["properties"][name]["anyOf"]
        forms.extend({"$ref": f"#/$defs/{untagged}"} for untagged in UNTAGGED_TARGETS)
    defs["PlanReply"]["properties"]["vda5050_order"] = VDA5050_ORDER_SCHEMA
    return schema


if __name__ == "__main__":  # python -m corridor.schemas.wire > docs/wire.schema.json
    print_schema(wire_json_schema())
