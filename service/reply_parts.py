"""The parts and the clearance of a reply, built where they are cheap: a fixed part (exit,
corridor, entry: the plant's shared pieces, ``corridor.core.planners.fixed``) and a prepared leg
(``corridor.core.leg_store``) once per plant and profile, a searched leg per reply.

A fixed part is recognised by its PartGeometry (built once per plant and shared by every plan
that drives the piece; a prepared leg's is kept in the leg store), its pose count and the exact
end rows of its slice of the path; its wire part (length, geometry, time profile) and the
clearance of its poses (with the profile's own checker) are kept in the plant's
``fixed_part_memo``, with its own measures (``path_measures``: length, gear changes, curvature,
heading change). The clearance of the path is the minimum over its parts (they partition the
poses, so the value is the one of ``CollisionChecker.clearance`` on the whole path); a searched
leg's is computed with the smallest value so far as the bound. With request obstacles (another
checker) every clearance is computed. The path's measures are its parts' combined with the joints
(``combined_measures``); parts that do not partition the path are measured whole.

A path made of kept parts only (a roadmap station pair of a prepared plant: fixed pieces and
prepared legs) is kept whole too, in the plant's ``path_memo``, keyed by its parts (kind, label,
geometry, pose range) and checked against the rows the keys and joints read (their index and
bytes kept with the entry): its ``ReplyParts`` (wire parts at
their pose ranges, clearance, measures) come back in one lookup, its parts as ``KeptParts``
holding their MessagePack bytes without poses (every ``start`` and ``end`` 0: what a reply
without sampled poses sends), so such a reply joins bytes instead of encoding its parts.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, NamedTuple

import msgspec
import numpy as np

from corridor.core.lru import LRUCache
from corridor.core.path import PathPart as CorePathPart
from corridor.core.path import path_metrics
from corridor.schemas.wire import PathColumns, PathPart

from .path_measures import NO_STEPS, Measures, combined_from_edges, edge_index, piece_measures

if TYPE_CHECKING:
    from collections.abc import Callable

    from corridor.core.collision import CollisionChecker
    from corridor.core.plant import Plant, VehicleProfile

#: The kinds of the plant's fixed pieces.
FIXED_KINDS = frozenset(("exit", "corridor", "entry"))
#: Bounds of one plant's memo of fixed parts (the pieces are a finite set; joints add variants).
MEMO_ENTRIES, MEMO_BYTES = 8192, 32 * 1024 * 1024
#: Bounds of one plant's memo of whole paths of kept parts (a station pair's path is one entry).
PATH_ENTRIES, PATH_BYTES = 4096, 32 * 1024 * 1024
#: Where the memos live on their plant (``Plant.geometry_memo``: dropped with the plant).
_MEMO_KEY, _PATH_MEMO_KEY = ("reply_parts",), ("reply_paths",)
#: The MessagePack of a reply's ``path`` without sampled poses.
_NO_COLUMNS = msgspec.Raw(msgspec.msgpack.encode(PathColumns()))


class KeptParts(list):
    """The wire parts of a kept path (a list, shared by its replies: read only), with
    ``none_msgpack``: the MessagePack of the list with every part's ``start`` and ``end`` 0,
    ``none_raw``: a reply's ``(path, parts)`` without sampled poses as Raw MessagePack
    (``CachedPlan.raw_parts``), and ``summary``: what a reply derives from the parts alone
    (``replies`` fills it on first use)."""

    __slots__ = ("none_msgpack", "none_raw", "summary")

    def __init__(self, wires: list[PathPart]) -> None:
        super().__init__(wires)
        self.none_msgpack = msgspec.msgpack.encode([msgspec.structs.replace(w, start=0, end=0) for w in wires])
        self.summary: object = None
        self.none_raw = (_NO_COLUMNS, msgspec.Raw(self.none_msgpack))

class FixedPart(msgspec.Struct, frozen=True):
    """A fixed part as a reply shows it: its wire part (``start``/``end`` of the plan it was first
    built for), the clearance of its poses with its profile's checker, its own measures
    (``piece_measures``), and the geometry it is of (kept so a recycled ``id`` never matches)."""

    geometry: object
    wire: PathPart
    clearance: float
    measures: Measures


class ReplyParts(NamedTuple):
    """What ``reply_parts`` gives: the wire parts, the clearance (nan without a checker) and the
    measures of the whole path."""

    wires: list[PathPart]
    clearance: float
    measures: Measures


def fixed_part_memo(plant: Plant) -> LRUCache:
    """The plant's memo of fixed parts, made on first use."""
    memo = plant.geometry_memo.get(_MEMO_KEY)
    if memo is None:
        memo = plant.geometry_memo.setdefault(_MEMO_KEY, LRUCache(MEMO_ENTRIES, MEMO_BYTES))
    return memo


def path_memo(plant: Plant) -> LRUCache:
    """The plant's memo of whole paths of kept parts, made on first use."""
    memo = plant.geometry_memo.get(_PATH_MEMO_KEY)
    if memo is None:
        memo = plant.geometry_memo.setdefault(_PATH_MEMO_KEY, LRUCache(PATH_ENTRIES, PATH_BYTES))
    return memo


def _key(profile: str, part: CorePathPart, joint: bytes, last: bytes) -> tuple:
    """What identifies a fixed part in a path: profile, kind, label, geometry, pose count, the
    joint row before it (``joint``: the time profile starts there; its first row for the first
    part) and its last row (``last``: x, y, theta), as bytes."""
    return (profile, part.kind, part.label, id(part.geometry), part.end - part.start, part.start == 0, joint, last)


def _nbytes(wire: PathPart) -> int:
    geometry = wire.geometry
    points = sum(len(b.control_points) for b in geometry.beziers) if geometry is not None else 0
    return 512 + 48 * (len(wire.speeds) + points)


def reply_parts(
    path_parts: list[CorePathPart],
    poses: np.ndarray,
    plant: Plant,
    profile: VehicleProfile,
    checker: CollisionChecker | None,
    wire_part: Callable[[CorePathPart, np.ndarray], PathPart],
    prepared: frozenset[str] | set[str] = frozenset(),
) -> ReplyParts:
    """The wire parts of a path (``wire_part(part, poses)`` for a part not kept yet), its
    clearance (nan without a checker) and its measures: fixed parts, and the legs labelled in
    ``prepared`` (the profile's prepared legs, whose geometry is kept with them), from the
    plant's memo; other legs, and every part under request or fleet-state obstacles (``checker``
    not the profile's), computed."""
    own = checker is profile.checker  # no request obstacles: the memo's clearances hold
    n = len(poses)
    if own and n >= 2 and path_parts and path_parts[-1].end == n:
        known = _known_path(path_parts, poses, profile.name, path_memo(plant), prepared)
        if known is not None:
            return known
    memo = fixed_part_memo(plant)
    count = len(path_parts)
    wires: list[PathPart | None] = [None] * count
    measured: list[Measures] = [NO_STEPS] * count
    legs: list[int] = []
    best = math.inf
    # the few rows the memo keys and the joints read, fetched at once (path_measures.edge_index)
    edge_rows = poses[edge_index(path_parts, n)] if n else poses[:0]
    blob, row_bytes, xyt_bytes = edge_rows.tobytes(), poses.shape[1] * poses.itemsize, 3 * poses.itemsize
    whole = own and n >= 2 and _partition(path_parts, n) and all(
        (p.kind in FIXED_KINDS or p.label in prepared) and p.geometry is not None and p.end > p.start
        for p in path_parts)
    for i, part in enumerate(path_parts):
        shared = part.kind in FIXED_KINDS or part.label in prepared
        # under request or fleet-state obstacles nothing is read from or written to the memo: a
        # kept wire part carries its segment's corridor widths, measured without those obstacles
        if not own or not shared or part.geometry is None or part.end <= part.start:
            legs.append(i)
            continue
        last = (3 * count + i) * row_bytes
        key = _key(profile.name, part, blob[i * row_bytes : (i + 1) * row_bytes], blob[last : last + xyt_bytes])
        kept = memo.get(key)
        if kept is None or kept.geometry is not part.geometry:
            rows = poses[part.start : part.end]
            clearance = profile.checker.clearance(rows)
            measures = piece_measures(poses, part.start, part.end)
            kept = FixedPart(part.geometry, wire_part(part, poses), clearance, measures)
            memo.put(key, kept, _nbytes(kept.wire))
        wire = kept.wire
        if wire.start != part.start or wire.end != part.end:
            wire = msgspec.structs.replace(wire, start=int(part.start), end=int(part.end))
        wires[i] = wire
        measured[i] = kept.measures
        best = min(best, kept.clearance)
    for i in legs:
        part = path_parts[i]
        if wires[i] is None:
            wires[i] = wire_part(part, poses)
        measured[i] = piece_measures(poses, part.start, part.end)
        if checker is not None and part.end > part.start:
            best = checker.clearance(poses[part.start : part.end], best)
    if _partition(path_parts, n):
        measures = combined_from_edges(n, path_parts, measured, edge_rows.tolist()) if n >= 2 else Measures(
            0.0, 0, 0.0, 0.0)
    else:  # parts that do not cover the path one after another: the whole path measured
        m = path_metrics(poses, None)
        measures = Measures(m.length, m.cusps, m.max_curvature, m.heading_change)
        if checker is not None:
            best = checker.clearance(poses)
    if checker is None:
        best = math.nan
    kept_wires = [w for w in wires if w is not None]
    if not whole:
        return ReplyParts(kept_wires, best, measures)
    made = ReplyParts(KeptParts(kept_wires), best, measures)
    index = np.asarray(edge_index(path_parts, n), dtype=np.intp)
    # the parts themselves are the memo's
    nbytes = 256 * len(kept_wires) + len(made.wires.none_msgpack) + len(blob) + index.nbytes
    kept_path = (tuple(p.geometry for p in path_parts), index, blob, made)
    path_memo(plant).put(_path_key(profile.name, path_parts), kept_path, nbytes)
    return made


def _path_key(profile: str, parts: list[CorePathPart]) -> tuple:
    """What identifies a path of kept parts in the path memo besides its rows: the profile and
    each part's kind, label, geometry and pose range."""
    return (profile, tuple((p.kind, p.label, id(p.geometry), p.start, p.end) for p in parts))


def _known_path(parts: list[CorePathPart], poses: np.ndarray, profile: str, paths: LRUCache,
                prepared: frozenset[str] | set[str]) -> ReplyParts | None:
    """The kept ReplyParts of a path of kept parts seen before: the same parts (kind, label, the
    very geometry objects, pose ranges) and the same rows where the keys and joints read them
    (``edge_index``, kept with the entry), else None."""
    known = paths.get(_path_key(profile, parts))
    if known is None:
        return None
    geometries, index, blob, made = known
    for g, p in zip(geometries, parts, strict=True):
        if g is not p.geometry or not (p.kind in FIXED_KINDS or p.label in prepared):
            return None
    return made if poses[index].tobytes() == blob else None


def _partition(parts: list[CorePathPart], n: int) -> bool:
    """True when ``parts`` cover poses ``0 .. n - 1`` one after another, without gaps or overlaps."""
    at = 0
    for part in parts:
        if part.start != at or part.end < part.start:
            return False
        at = part.end
    return at == n
