"""Pre-encoded cache-hit replies: the MessagePack bytes of one remembered request's hit reply,
with its three per-reply timing numbers patched in place.

A hit reply differs from the previous hit of the same payload only in ``timing.total_ms``,
``decode_ms`` and ``encode_ms`` (the request id, instance, poses and plan are those of the
payload and the cached plan). MessagePack writes every float as 9 bytes (``0xcb`` and a big-endian
IEEE 754 double), so the template is the reply encoded once with three sentinel values in those
fields and their offsets; ``render`` copies the bytes and writes the real numbers there. The
bytes are exactly what ``outcome.encode_outcome`` encodes for the same hit (a test checks it).
A template belongs to one cached plan entry: a new entry (replanned, reloaded) needs a new one.
"""

from __future__ import annotations

import struct
import time

from corridor.schemas.wire import PlanRequest, RequestRecord, Timing

from .cache import CachedPlan
from .codec import encode
from .replies import vehicle_fields

#: Distinct doubles no timing can take, so each occurs once in the encoded reply.
_SENTINELS = (-1.2345678901234567e-300, -2.3456789012345678e-300, -3.4567890123456789e-300)
_DOUBLE = struct.Struct(">d")


class HitTemplate:
    """The encoded hit reply of one request for one cached plan ``entry``."""

    __slots__ = ("entry", "data", "offsets", "render_ms", "record")

    def __init__(self, entry: CachedPlan, data: bytes, offsets: tuple[int, int, int]) -> None:
        self.entry = entry
        self.data = data
        self.offsets = offsets
        self.render_ms = 0.0  # the last render's duration: the next reply's encode_ms
        self.record: RequestRecord | None = None  # the first hit's record: the others differ in timings

    def render(self, total_ms: float, decode_ms: float) -> bytes:
        """The reply bytes with these timings (``encode_ms``: the previous render's time, as a
        reply cannot hold its own encoding time)."""
        t0 = time.perf_counter()
        buf = bytearray(self.data)
        total, decode, enc = self.offsets
        _DOUBLE.pack_into(buf, total, total_ms)
        _DOUBLE.pack_into(buf, decode, decode_ms)
        _DOUBLE.pack_into(buf, enc, self.render_ms)
        data = bytes(buf)
        self.render_ms = (time.perf_counter() - t0) * 1000.0
        return data


def hit_template(entry: CachedPlan, request: PlanRequest, instance: str) -> HitTemplate | None:
    """The template of ``request``'s hit reply from ``entry`` in MessagePack, or None when the
    request asks for something a template does not hold (a VDA 5050 order, poses at another
    spacing than the planner's: sampled per request) or the sentinels are not found once each."""
    if request.vda5050 is not None:
        return None
    if entry.spacing_for(request.poses, request.spacing) not in (None, entry.reply.spacing):
        return None
    timing = Timing(total_ms=_SENTINELS[0], decode_ms=_SENTINELS[1], encode_ms=_SENTINELS[2], phases={}, legs=[])
    shell = entry.reply_for(
        "msgpack",
        request.poses,
        request.spacing,
        vda5050_order=None,
        cache_hit=True,
        shared=False,
        request_id=request.request_id,
        instance=instance,
        timing=timing,
        **vehicle_fields(request, entry.reply.profile or entry.reply.vehicle),
    )
    data = encode(shell, "msgpack")
    offsets = []
    for value in _SENTINELS:
        needle = b"\xcb" + _DOUBLE.pack(value)
        at = data.find(needle)
        if at < 0 or data.find(needle, at + 1) >= 0:
            return None
        offsets.append(at + 1)
    return HitTemplate(entry, data, (offsets[0], offsets[1], offsets[2]))
