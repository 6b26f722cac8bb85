"""Wire codec of the service: format detection, decoding with field-naming errors (payloads and
selector parameters), encoding. Checking and converting a decoded request: ``adapter``.

A query is JSON when its Zenoh encoding says JSON, when its payload's first byte after an
optional UTF-8 byte order mark and any blanks is ``{`` (the zenoh CLI sends bare bytes; a
MessagePack PlanRequest, a map, never starts with those bytes), or, without payload, when its
selector has ``format=json``; otherwise MessagePack. Replies use the request's format.

Targets: a pose array ``[x, y, theta]`` becomes a Pose, and a pose object without the ``kind`` tag
(``{"x": .., "y": .., "theta": ..}``; an object with ``id`` and no tag is a station) is read in a
second pass that adds the tag, so the decoded PlanRequest always holds Pose or StationRef objects.

Decoding errors name the field: also a value nested too deep for the decoder and, in JSON, a key
given twice in one object (``payload_scan``).
"""

from __future__ import annotations

import re
from typing import Any, Literal

import msgspec

from corridor.schemas.wire import ErrorInfo, PlanRequest, Pose, Target

from .payload_scan import WIRE_NESTING, deep_json_field, deep_msgpack_field, duplicate_key

Format = Literal["msgpack", "json"]

_msgpack_encoder = msgspec.msgpack.Encoder()
_json_encoder = msgspec.json.Encoder()
_request_decoders = {
    "msgpack": msgspec.msgpack.Decoder(PlanRequest),
    "json": msgspec.json.Decoder(PlanRequest),
}
_FIELD_RE = re.compile(r" - at `\$\.?([^`]*)`")
_UNKNOWN_RE = re.compile(r"unknown field `([^`]*)`")
_MISSING_RE = re.compile(r"missing required field `([^`]*)`")
_UTF8_BOM = b"\xef\xbb\xbf"
_JSON_LEAD = re.compile(rb"(?:\xef\xbb\xbf)?[ \t\r\n]*")  # what may precede a JSON payload's '{'
_JSON_FIRST = frozenset(b"{ \t\r\n\xef")  # the bytes a JSON payload may start with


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
        if payload[0] not in _JSON_FIRST:  # a MessagePack map (0x80-0x8f, 0xde, 0xdf): no scan
            return "msgpack"
        lead = _JSON_LEAD.match(payload)
        first = lead.end() if lead is not None else 0
        return "json" if payload[first : first + 1] == b"{" else "msgpack"
    if parameters and re.search(r"(^|[;&])format=json($|[;&])", parameters):
        return "json"
    return "msgpack"


def encode(message: Any, fmt: Format) -> bytes:
    """Encode a wire message (msgspec Struct, possibly holding msgspec.Raw parts)."""
    return _json_encoder.encode(message) if fmt == "json" else _msgpack_encoder.encode(message)


def decode(data: bytes, kind: type, fmt: Format) -> Any:
    """Decode ``data`` as wire type ``kind`` (JSON may start with a UTF-8 byte order mark)."""
    if fmt == "json":
        return msgspec.json.decode(_without_bom(data), type=kind)
    return msgspec.msgpack.decode(data, type=kind)


def _without_bom(data: bytes) -> bytes | memoryview:
    return memoryview(data)[len(_UTF8_BOM) :] if data.startswith(_UTF8_BOM) else data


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


#: Keys that make a start object without ``kind`` a VDA 5050 state (docs/wire.md).
_STATE_KEYS = frozenset(("agvPosition", "mobileRobotPosition", "lastNodeId"))


def _tag_targets(data: bytes | memoryview, fmt: Format) -> PlanRequest | None:
    """The PlanRequest of a payload whose start or goal is an object without ``kind``, recognised
    by its shape in the untyped decoding: the tag is added (``station`` when it has ``id``, else
    ``pose``) and the request converted again; None when the payload is not an object with such
    a target, or when even its untyped decoding fails (the typed decoding's error then stands)."""
    try:
        raw = msgspec.json.decode(data) if fmt == "json" else msgspec.msgpack.decode(data)
    except (msgspec.ValidationError, msgspec.DecodeError, RecursionError):
        return None
    if not isinstance(raw, dict):
        return None
    tagged = False
    for name in ("start", "goal"):
        target = raw.get(name)
        if isinstance(target, dict) and "kind" not in target:
            if name == "start" and _STATE_KEYS & target.keys():  # a vehicle's VDA 5050 state as it sent it
                raw[name] = {"kind": "vda5050_state", "state": target}
            else:
                raw[name] = {"kind": "station" if "id" in target else "pose", **target}
            tagged = True
    return msgspec.convert(raw, PlanRequest) if tagged else None


def _pose_arrays_to_poses(request: PlanRequest) -> PlanRequest:
    """``request`` with every pose array target turned into a Pose: the one form of a pose the
    adapter reads."""
    for name in ("start", "goal"):
        target = getattr(request, name)
        if isinstance(target, tuple):
            setattr(request, name, Pose(*target))
    return request


def decode_plan_request(payload: bytes | None, fmt: Format) -> PlanRequest:
    """Decode a PlanRequest, raising ServiceError(bad_request) that names the wrong field."""
    if not payload:
        raise ServiceError("bad_request", "payload", "a PlanRequest payload is required (start and goal)")
    data = _without_bom(payload) if fmt == "json" else payload
    try:
        try:
            request = _request_decoders[fmt].decode(data)
        except msgspec.ValidationError:
            request = _tag_targets(data, fmt)  # an untagged target object, else the typed error
            if request is None:
                raise
    except (msgspec.ValidationError, msgspec.DecodeError) as exc:
        raise _error_from_msgspec(exc, fmt) from None
    except RecursionError:
        raw = bytes(data)
        field = deep_json_field(raw) if fmt == "json" else deep_msgpack_field(raw)
        raise ServiceError(
            "bad_request",
            field or "payload",
            f"{field or 'payload'}: nested deeper than the decoder allows (a PlanRequest nests at most "
            f"{WIRE_NESTING} levels)",
        ) from None
    if fmt == "json":
        repeated = duplicate_key(bytes(data))
        if repeated is not None:
            raise ServiceError("bad_request", repeated, f"{repeated}: key given twice in one JSON object")
    return _pose_arrays_to_poses(request)


def _parameter_number(text: str) -> float:
    """``float`` of ASCII text only (Python's ``float`` also reads ``"١٣"`` and ``"1_0"``)."""
    if not text.isascii() or "_" in text:
        raise ValueError(f"{text!r} is not an ASCII decimal number")
    return float(text)


def _parameter_target(name: str, text: str) -> Target:
    if text.count(",") in (1, 2):
        try:
            numbers = [_parameter_number(part) for part in text.split(",")]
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
        if name in values:
            raise ServiceError("bad_request", name, f"selector parameter {name} given twice")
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
                try:
                    request[name] = _parameter_number(text)
                except ValueError:
                    raise ServiceError("bad_request", name, f"timeout={text!r}: seconds, a number") from None
            elif name == "use_cache":
                request[name] = text.lower() not in ("0", "false", "no", "off")
            else:
                request[name] = text
        return _pose_arrays_to_poses(msgspec.convert(request, PlanRequest))
    except msgspec.ValidationError as exc:
        raise _error_from_msgspec(exc, "json") from None
    except ValueError as exc:
        raise ServiceError("bad_request", "parameters", f"invalid selector parameters: {exc}") from None
