"""Scans of a raw request payload for what the msgspec decoder does not report by field: the
field whose value nests too deep (the decoder only raises ``RecursionError``) and, for JSON,
a key given twice in one object (the decoder keeps the last silently). Neither recurses.
"""

from __future__ import annotations

import json
import re
import struct
from typing import Any

#: How deep a valid PlanRequest nests: request > obstacles > polygon > points > point.
WIRE_NESTING = 5
#: Containers deeper than this are "too deep" when naming the field of a RecursionError.
DEPTH_LIMIT = 64

_JSON_TOKEN = re.compile(rb'"(?:[^"\\]|\\.)*"(\s*:)?|[\[\]{}]')


def _json_key(token: bytes) -> str:
    text = token[: token.rindex(b'"') + 1]
    try:
        return str(json.loads(text))
    except ValueError:
        return text[1:-1].decode("utf-8", "replace")


def deep_json_field(payload: bytes, limit: int = DEPTH_LIMIT) -> str | None:
    """The top-level key of a JSON object whose value nests more than ``limit`` containers deep
    (None if none does)."""
    depth = 0
    key: str | None = None
    for match in _JSON_TOKEN.finditer(payload):
        first = match.group()[0]
        if first in b"[{":
            depth += 1
            if depth > limit:
                return key
        elif first in b"]}":
            depth -= 1
        elif depth == 1 and match.group(1) is not None:
            key = _json_key(match.group())
    return None


# MessagePack headers: fixed item sizes, (length bytes, extra bytes) of sized items, and
# (count bytes, items per element) of containers (https://github.com/msgpack/msgpack/blob/master/spec.md).
_FIXED_SIZE = {
    0xC0: 1, 0xC2: 1, 0xC3: 1, 0xCA: 5, 0xCB: 9, 0xCC: 2, 0xCD: 3, 0xCE: 5, 0xCF: 9,
    0xD0: 2, 0xD1: 3, 0xD2: 5, 0xD3: 9, 0xD4: 3, 0xD5: 4, 0xD6: 6, 0xD7: 10, 0xD8: 18,
}  # fmt: skip
_SIZED = {0xC4: (1, 0), 0xC5: (2, 0), 0xC6: (4, 0), 0xC7: (1, 1), 0xC8: (2, 1), 0xC9: (4, 1),
          0xD9: (1, 0), 0xDA: (2, 0), 0xDB: (4, 0)}  # fmt: skip
_CONTAINER = {0xDC: (2, 1), 0xDD: (4, 1), 0xDE: (2, 2), 0xDF: (4, 2)}
_UINT = {1: ">B", 2: ">H", 4: ">I"}


def _msgpack_item(data: bytes, pos: int) -> tuple[int, int, str | None]:
    """(end of the item's header or whole scalar, children it opens, its text if a string)."""
    byte = data[pos]
    if byte <= 0x7F or byte >= 0xE0:
        return pos + 1, 0, None
    if byte <= 0x8F:
        return pos + 1, 2 * (byte & 0x0F), None
    if byte <= 0x9F:
        return pos + 1, byte & 0x0F, None
    if byte <= 0xBF:
        end = pos + 1 + (byte & 0x1F)
        return end, 0, data[pos + 1 : end].decode("utf-8", "replace")
    if byte in _FIXED_SIZE:
        return pos + _FIXED_SIZE[byte], 0, None
    if byte in _SIZED:
        width, extra = _SIZED[byte]
        (length,) = struct.unpack_from(_UINT[width], data, pos + 1)
        start = pos + 1 + width + extra
        text = data[start : start + length].decode("utf-8", "replace") if byte >= 0xD9 else None
        return start + length, 0, text
    if byte in _CONTAINER:
        width, per = _CONTAINER[byte]
        (count,) = struct.unpack_from(_UINT[width], data, pos + 1)
        return pos + 1 + width, per * count, None
    raise ValueError(f"byte 0x{byte:02x} starts no MessagePack item")


def deep_msgpack_field(payload: bytes, limit: int = DEPTH_LIMIT) -> str | None:
    """The top-level key of a MessagePack map whose value nests more than ``limit`` containers
    deep (None if none does or the payload is not MessagePack)."""
    left: list[int] = []  # items still to come in each open container
    key: str | None = None
    pos = 0
    try:
        while pos < len(payload):
            is_key = len(left) == 1 and left[0] % 2 == 0
            pos, children, text = _msgpack_item(payload, pos)
            if left:
                left[-1] -= 1
            if is_key:
                key = text
            if children:
                left.append(children)
                if len(left) > limit:
                    return key
            while left and left[-1] == 0:
                left.pop()
            if not left:
                return None
    except (ValueError, IndexError, struct.error):
        return None
    return None


class _Duplicate:
    """What an object with a repeated key (or holding one) decodes to in ``duplicate_key``."""

    __slots__ = ("path",)

    def __init__(self, path: str) -> None:
        self.path = path


def _inner_path(value: Any) -> str | None:
    """The path below ``value`` to the duplicate it holds, if any."""
    if isinstance(value, _Duplicate):
        return "." + value.path
    if isinstance(value, list):
        for i, item in enumerate(value):
            below = _inner_path(item)
            if below is not None:
                return f"[{i}]{below}"
    return None


def duplicate_key(payload: bytes) -> str | None:
    """The path (``start.x``, ``obstacles[1].radius``) of the first key given twice in one
    object of a JSON document, or None. One pass of the standard library's C scanner; nested
    lists are searched only after a duplicate was found. Call it on payloads msgspec decoded
    (so nesting is shallow)."""
    found = False

    def pairs_hook(pairs: list[tuple[str, Any]]) -> _Duplicate | None:
        nonlocal found
        if found:
            for key, value in pairs:
                below = _inner_path(value)
                if below is not None:
                    return _Duplicate(key + below)
        seen: set[str] = set()
        for key, _ in pairs:
            if key in seen:
                found = True
                return _Duplicate(key)
            seen.add(key)
        return None

    try:
        result = json.loads(payload, object_pairs_hook=pairs_hook)
    except (ValueError, RecursionError):
        return None
    return result.path if isinstance(result, _Duplicate) else None
