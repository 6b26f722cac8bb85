"""Grant receipts: what a store keeps of each vehicle's last grant so that the same request sent
again (its reply lost with an instance killed or drained mid-grant) is answered with the same
grant instead of being scheduled twice or refused (docs/fleet.md, *Re-sent requests*).

A receipt names the request (``request``: a digest of the request without its ``timeout``, which
a client's retry lowers), the plan id its windows are held under, the departure and waits of its
schedule, and the path scheduled (``path``: a digest of the plan's parts, the same on every
instance that plans or receives that path). Stores write it in the grant's own transaction."""

from __future__ import annotations

import hashlib
import json
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import msgspec


@dataclass(frozen=True)
class Receipt:
    """A vehicle's last grant: request digest, plan id, departure, waits (free-running drive
    time, duration), path digest."""

    request: str
    plan_id: str
    depart_at: float
    waits: tuple[tuple[float, float], ...] = ()
    path: str = ""

    def to_json(self) -> str:
        return json.dumps({"request": self.request, "plan_id": self.plan_id, "depart_at": self.depart_at,
                           "waits": [list(w) for w in self.waits], "path": self.path})

    @classmethod
    def from_json(cls, text: str) -> Receipt | None:
        """The receipt ``text`` holds (None when it is not one: a newer or damaged row)."""
        try:
            d = json.loads(text)
            return cls(str(d["request"]), str(d["plan_id"]), float(d["depart_at"]),
                       tuple((float(a), float(b)) for a, b in d.get("waits", ())), str(d.get("path", "")))
        except (ValueError, KeyError, TypeError):
            return None


def request_digest(request: Any) -> str:
    """The digest naming a plan request (a msgspec Struct) across its attempts: every field but
    ``timeout`` (a retry carries the time left), so a re-sent request has the same digest and a
    new one (another departure, goal or ``request_id``) another."""
    same = msgspec.structs.replace(request, timeout=None)
    return hashlib.blake2b(msgspec.msgpack.encode(same), digest_size=12).hexdigest()


def path_digest(parts: Iterable[Any]) -> str:
    """The digest of a plan's path by its parts (kind, label, length and duration, rounded to
    1 mm / 1 ms): the same for the plan an instance computed and the copy another received."""
    rows = [(p.kind, p.label, round(float(p.length), 3), round(float(p.duration), 3)) for p in parts]
    return hashlib.blake2b(repr(rows).encode(), digest_size=12).hexdigest()
