"""Wire codec of the service: format detection, decoding with field-naming errors, encoding,
request limits, and station-or-pose normalisation.

A query is JSON when its Zenoh encoding says JSON, when its payload's first non-blank byte is
``{`` (the zenoh CLI sends bare bytes), or, without payload, when its selector has
``format=json``; otherwise MessagePack. Replies use the request's format.
"""

from __future__ import annotations

import math
import re
from typing import Any, Literal

import msgspec

from corridor.schemas.wire import (
    CircleObstacle,
    ErrorInfo,
    PlanRequest,
    PolygonObstacle,
    Pose,
    StationRef,
    Target,
)

Format = Literal["msgpack", "json"]
MSGPACK_ENCODING = "application/msgpack"
JSON_ENCODING = "application/json"

_msgpack_encoder = msgspec.msgpack.Encoder()
_json_encoder = msgspec.json.Encoder()
_request_decoders = {
    "msgpack": msgspec.msgpack.Decoder(PlanRequest),
    "json": msgspec.json.Decoder(PlanRequest),
}
_FIELD_RE = re.compile(r" - at `\$\.?([^`]*)`")
_UNKNOWN_RE = re.compile(r"unknown field `([^`]*)`")
_MISSING_RE = re.compile(r"missing required field `([^`]*)`")


class ServiceError(Exception):
    """A request the service answers with an error reply (``code`` is a wire ErrorCode)."""

    def __init__(self, code: str, field: str | None, message: str) -> None:
        super().__init__(message)
        self.code = code
        self.field = field
        self.message = message

    def info(self) -> ErrorInfo:
        """The wire form of this error."""
        return ErrorInfo(code=self.code, message=self.message, field=self.field)  # type: ignore[arg-type]


def detect_format(payload: bytes | None, encoding: str | None = None, parameters: str = "") -> Format:
    """The format of a query (and so of its reply); see the module docstring."""
    if encoding and "json" in encoding.lower():
        return "json"
    if payload:
        for byte in payload[:64]:
            if byte in b" \t\r\n":
                continue
            return "json" if byte == 0x7B else "msgpack"  # '{'
        return "msgpack"
    if parameters and re.search(r"(^|[;&])format=json($|[;&])", parameters):
        return "json"
    return "msgpack"


def zenoh_encoding(fmt: Format) -> str:
    """The Zenoh encoding string of a reply in ``fmt``."""
    return JSON_ENCODING if fmt == "json" else MSGPACK_ENCODING


def encode(message: Any, fmt: Format) -> bytes:
    """Encode a wire message (msgspec Struct, possibly holding msgspec.Raw parts)."""
    return _json_encoder.encode(message) if fmt == "json" else _msgpack_encoder.encode(message)


def decode(data: bytes, kind: type, fmt: Format) -> Any:
    """Decode ``data`` as wire type ``kind``."""
    if fmt == "json":
        return msgspec.json.decode(data, type=kind)
    return msgspec.msgpack.decode(data, type=kind)


def _error_from_msgspec(exc: Exception, fmt: Format) -> ServiceError:
    text = str(exc)
    if isinstance(exc, msgspec.ValidationError):
        match = _FIELD_RE.search(text)
        field = match.group(1) if match else None
        for pattern in (_UNKNOWN_RE, _MISSING_RE):
            named = pattern.search(text)
            if named:
                field = f"{field}.{named.group(1)}" if field else named.group(1)
        return ServiceError("bad_request", field or "payload", f"invalid PlanRequest: {text}")
    return ServiceError("bad_request", "payload", f"payload is not valid {fmt}: {text}")


def decode_plan_request(payload: bytes | None, fmt: Format) -> PlanRequest:
    """Decode a PlanRequest, raising ServiceError(bad_request) that names the wrong field."""
    if not payload:
        raise ServiceError("bad_request", "payload", "a PlanRequest payload is required (start and goal)")
    try:
        return _request_decoders[fmt].decode(payload)
    except (msgspec.ValidationError, msgspec.DecodeError) as exc:
        raise _error_from_msgspec(exc, fmt) from None


def _finite(field: str, value: float) -> None:
    if not math.isfinite(value):
        raise ServiceError("bad_request", field, f"{field}={value!r} must be a finite number")


def check_request(
    request: PlanRequest,
    *,
    max_obstacles: int,
    max_polygon_points: int,
    max_timeout: float,
) -> None:
    """Check limits and numbers before any planning; raises ServiceError(bad_request) naming the
    field and the limit."""
    if request.v != 1:
        raise ServiceError("bad_request", "v", f"unsupported wire version {request.v}; this service speaks 1")
    for name in ("start", "goal"):
        target = getattr(request, name)
        if isinstance(target, Pose):
            for axis in ("x", "y", "theta"):
                _finite(f"{name}.{axis}", getattr(target, axis))
        elif isinstance(target, str | StationRef) and not str(station_id(target)).strip():
            raise ServiceError("bad_request", name, f"{name}: empty station id")
    if request.timeout is not None:
        _finite("timeout", request.timeout)
        if request.timeout <= 0:
            raise ServiceError("bad_request", "timeout", f"timeout={request.timeout} must be > 0 seconds")
        if request.timeout > max_timeout:
            raise ServiceError(
                "bad_request",
                "timeout",
                f"timeout={request.timeout} s is over the limit max_timeout={max_timeout} s",
            )
    if len(request.obstacles) > max_obstacles:
        raise ServiceError(
            "bad_request",
            "obstacles",
            f"{len(request.obstacles)} obstacles is over the limit max_obstacles={max_obstacles}",
        )
    for i, obstacle in enumerate(request.obstacles):
        where = f"obstacles[{i}]"
        if isinstance(obstacle, CircleObstacle):
            for axis in ("x", "y", "radius"):
                _finite(f"{where}.{axis}", getattr(obstacle, axis))
            if obstacle.radius <= 0:
                raise ServiceError(
                    "bad_request", f"{where}.radius", f"{where}.radius={obstacle.radius} must be > 0"
                )
        else:
            if len(obstacle.points) < 3:
                raise ServiceError("bad_request", f"{where}.points", f"{where}: a polygon needs >= 3 points")
            if len(obstacle.points) > max_polygon_points:
                raise ServiceError(
                    "bad_request",
                    f"{where}.points",
                    f"{where}: {len(obstacle.points)} points is over the limit "
                    f"max_polygon_points={max_polygon_points}",
                )
            for j, (px, py) in enumerate(obstacle.points):
                _finite(f"{where}.points[{j}]", px)
                _finite(f"{where}.points[{j}]", py)


def station_id(target: int | str | StationRef) -> int | str:
    """Canonical station id: ``13``, ``"13"`` and ``{"kind": "station", "id": "13"}`` -> ``13``."""
    value = target.id if isinstance(target, StationRef) else target
    if isinstance(value, str):
        text = value.strip()
        if text.lstrip("-").isdigit():
            return int(text)
        return text
    return value


def core_target(target: Target) -> int | str | tuple[float, float, float]:
    """The value ``plan_route`` takes: a station id or an ``(x, y, theta)`` pose."""
    if isinstance(target, Pose):
        return (float(target.x), float(target.y), float(target.theta))
    return station_id(target)


def target_key(target: Target) -> tuple:
    """A hashable cache-key part for a target (poses rounded to 1 micrometre / microradian)."""
    if isinstance(target, Pose):
        return ("pose", round(target.x, 6), round(target.y, 6), round(target.theta, 6))
    return ("station", str(station_id(target)))


def target_text(target: Target) -> str:
    """A short human form of a target for telemetry records."""
    if isinstance(target, Pose):
        return f"{target.x:.3f},{target.y:.3f},{target.theta:.4f}"
    return str(station_id(target))


def obstacles_key(obstacles: list) -> tuple:
    """A hashable cache-key part for request obstacles (order kept: it is the caller's)."""
    parts: list[tuple] = []
    for obstacle in obstacles:
        if isinstance(obstacle, CircleObstacle):
            parts.append(("circle", round(obstacle.x, 6), round(obstacle.y, 6), round(obstacle.radius, 6)))
        elif isinstance(obstacle, PolygonObstacle):
            parts.append(("polygon", tuple((round(x, 6), round(y, 6)) for x, y in obstacle.points)))
    return tuple(parts)


def _parameter_target(name: str, text: str) -> Target:
    if text.count(",") in (1, 2):
        try:
            numbers = [float(part) for part in text.split(",")]
        except ValueError:
            raise ServiceError(
                "bad_request", name, f"{name}={text!r}: a pose is x,y[,theta] in metres/radians"
            ) from None
        return Pose(*numbers)
    return text


def request_from_parameters(parameters: str) -> PlanRequest:
    """A PlanRequest from selector parameters, e.g. ``start=13;goal=19;algorithm=waypoint``
    (poses as ``x,y,theta``); for queries without payload. Keys starting with ``_`` and
    ``format`` are ignored."""
    values: dict[str, Any] = {}
    for item in re.split(r"[;&]", parameters or ""):
        if not item:
            continue
        name, _, text = item.partition("=")
        name = name.strip()
        if not name or name.startswith("_") or name == "format":
            continue
        values[name] = text.strip()
    if "start" not in values or "goal" not in values:
        raise ServiceError(
            "bad_request",
            "payload",
            "a PlanRequest is required: send a payload, or selector parameters start=..;goal=..",
        )
    try:
        request: dict[str, Any] = {}
        for name, text in values.items():
            if name in ("start", "goal"):
                request[name] = _parameter_target(name, text)
            elif name == "timeout":
                request[name] = float(text)
            elif name == "use_cache":
                request[name] = text.lower() not in ("0", "false", "no", "off")
            else:
                request[name] = text
        return msgspec.convert(request, PlanRequest)
    except msgspec.ValidationError as exc:
        raise _error_from_msgspec(exc, "json") from None
    except ValueError as exc:
        raise ServiceError("bad_request", "parameters", f"invalid selector parameters: {exc}") from None
