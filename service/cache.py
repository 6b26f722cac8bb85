"""The fleet-wide plan cache and its key, single-flight, and the Hybrid A* leg cache.

- ``LRUCache``: thread-safe LRU bounded by entries and bytes (``corridor.core.lru``, re-exported).
- ``PlanKey`` / ``plan_key``: what makes two routes on one plant the same question.
- ``PlanCache``: whole PlanReplies keyed by plant id and version, vehicle, algorithm, start,
  goal and obstacles; keeps each reply's path pre-encoded per wire format so a hit costs a
  small encode, not a re-encode of thousands of poses, and the planner's poses for the fleet
  state's invalidation (``fleet_state``).
- ``SingleFlight``: identical concurrent requests compute once; followers wait on the leader.
- ``LegCache`` / ``new_leg_cache``: what ``plan_route(..., leg_cache=...)`` gets: ``get(key)`` /
  ``put(key, result)`` of SearchResults for legs between fixed roadmap points, one per plant version.
- ``PathOutline`` (``path_outline``, re-exported): what the fleet state's invalidation reads of an entry.
"""

from __future__ import annotations

import math
import sys
import threading
from collections.abc import Callable, Hashable, Iterable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import msgspec
import numpy as np

from corridor.core.lru import LRUCache
from corridor.core.request import RouteRequest, Target
from corridor.schemas.path_sampling import pieces, sample_parts
from corridor.schemas.wire import PathColumns, PlanReply

from .codec import Format, encode
from .path_outline import OUTLINE_STRIDE, PathOutline, _Outlined  # noqa: F401 - re-exported
from .reply_parts import KeptParts

if TYPE_CHECKING:
    from .plant_backend import PlantBackend
    from .settings import ServiceSettings


@dataclass(frozen=True)
class PlanKey:
    """What makes two plan requests the same question."""

    plant: str
    plant_version: str
    vehicle: str
    algorithm: str
    start: tuple
    goal: tuple
    obstacles: tuple = ()


def target_key(target: Target) -> tuple:
    """A hashable plan-cache key part for a core target (poses rounded to 1 micrometre / microradian)."""
    if isinstance(target, str):
        return ("station", target)
    x, y, theta = target
    return ("pose", round(x, 6), round(y, 6), round(theta, 6))


def plan_key(backend: PlantBackend, route: RouteRequest) -> PlanKey:
    """What makes two routes on ``backend``'s plant the same question for the plan cache."""
    return PlanKey(
        backend.id,
        backend.version,
        route.vehicle or backend.default_vehicle(),
        route.algorithm.value,
        target_key(route.start),
        target_key(route.goal),
        route.obstacles.key,
    )


#: Poses the cache samples from one entry's geometry at most (a 2 km path at the finest request
#: spacing, 0.01 m): a bound whatever the geometry says (a shared plan is checked before, too).
MAX_SAMPLED_POSES = 200_000


def sampled_count(parts: Iterable[Any], spacing: float) -> int:
    """An upper bound of the poses ``sample_parts(parts, spacing)`` makes, from the geometry
    alone (a Bezier segment by its control polygon, which is no shorter than the curve)."""
    if not spacing > 0.0 or not math.isfinite(spacing):
        raise ValueError(f"spacing={spacing!r} must be a positive number of metres")
    count = 1
    for part in parts:
        geometry = part.geometry
        if geometry is None:
            continue
        for m in geometry.motions:
            count += pieces(abs(m.length), spacing) if math.isfinite(m.length) else MAX_SAMPLED_POSES
        for b in geometry.beziers:
            points = b.control_points
            polygon = sum(math.hypot(q[0] - p[0], q[1] - p[1]) for p, q in zip(points, points[1:], strict=False))
            count += pieces(polygon, spacing) + 1 if math.isfinite(polygon) else MAX_SAMPLED_POSES
    return count


def bounded_sample(parts: list[Any], spacing: float) -> tuple[list[list[float]], list[tuple[int, int]]]:
    """``sample_parts`` when the geometry makes at most ``MAX_SAMPLED_POSES`` poses; else
    ValueError naming ``spacing``, before anything is sampled."""
    count = sampled_count(parts, spacing)
    if count > MAX_SAMPLED_POSES:
        raise ValueError(f"spacing={spacing!r}: the path would have {count} poses, over {MAX_SAMPLED_POSES}")
    return sample_parts(parts, spacing)


@dataclass(eq=False)
class CachedPlan(_Outlined):
    """A successful reply, its path/parts/metrics pre-encoded per format (filled lazily), and the
    planner's poses (``path_poses``, (N, >= 3): x, y, theta first) that the fleet state's
    invalidation checks; ``nbytes`` is the encoded reply's size, the plan cache counts all it keeps
    (``entry_nbytes``)."""

    reply: PlanReply
    nbytes: int
    path_poses: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    _raw: dict[tuple[str, float | None], tuple[msgspec.Raw, msgspec.Raw]] = field(default_factory=dict)
    shell_ms: float = 0.0  # the last encoding time of the reply around the pre-encoded parts
    under: frozenset[str] = frozenset()  # the fleet-state items it was planned under (fleet_state)
    _outline: PathOutline | None = None

    def poses(self, lo: int = 0, hi: int | None = None) -> np.ndarray:
        """The planner's poses ``[lo, hi)`` as an (N, 3) array (x, y, theta)."""
        return self.path_poses[lo:hi, :3]

    def spacing_for(self, poses: str, spacing: float | None) -> float | None:
        """The spacing a request's ``poses``/``spacing`` ask for (None: no poses)."""
        if poses == "none":
            return None
        return self.reply.spacing if spacing is None else float(spacing)

    def columns(self, spacing: float | None) -> PathColumns:
        """Sampled poses: none (``spacing`` None), the planner's own (at the reply's spacing) or
        the geometry sampled at ``spacing``."""
        if spacing is None:
            return PathColumns()
        if spacing == self.reply.spacing or not self.reply.parts:
            return self.reply.path
        rows, _ = bounded_sample(self.reply.parts, spacing)
        return _columns(rows, spacing)

    def raw_parts(
        self, fmt: Format, poses: str = "sampled", spacing: float | None = None
    ) -> tuple[msgspec.Raw, msgspec.Raw]:
        """``(path, parts)`` of the reply as already-encoded ``fmt`` bytes, with the poses a request
        asks for (``poses`` "none", or "sampled" at ``spacing``, default the planner's; without
        poses the parts' pose ranges read 0). The planner's spacing and none are encoded once;
        another spacing is sampled and encoded each time."""
        at = self.spacing_for(poses, spacing)
        native = at is None or at == self.reply.spacing
        raw = self._raw.get((fmt, at)) if native else None
        if raw is None:
            parts = self.reply.parts
            columns = None
            if at is None and fmt == "msgpack" and isinstance(parts, KeptParts):
                raw = parts.none_raw  # encoded once per kept path (reply_parts)
                self._raw[(fmt, at)] = raw
                return raw
            if at is None:
                parts = [msgspec.structs.replace(p, start=0, end=0) for p in parts]
            elif not native:
                rows, ranges = bounded_sample(parts, at)  # once: the columns and the parts' ranges
                columns = _columns(rows, at)
                parts = [msgspec.structs.replace(p, start=a, end=b) for p, (a, b) in zip(parts, ranges, strict=True)]
            if columns is None:
                columns = self.columns(at)
            raw = (msgspec.Raw(encode(columns, fmt)), msgspec.Raw(encode(parts, fmt)))
            if native:
                self._raw[(fmt, at)] = raw
        return raw

    def reply_for(
        self, fmt: Format, poses: str = "sampled", spacing: float | None = None, **changes: Any
    ) -> PlanReply:
        """A copy of the reply with ``changes`` applied and the heavy fields as pre-encoded Raw
        (poses as in ``raw_parts``); encode it with ``codec.encode(..., fmt)`` (the same ``fmt``) only."""
        path, parts = self.raw_parts(fmt, poses, spacing)
        return msgspec.structs.replace(self.reply, path=path, parts=parts, **changes)


def _columns(rows: list[list[float]], spacing: float) -> PathColumns:
    """PathColumns of sampled rows (x, y, theta, gear)."""
    return PathColumns(
        x=[r[0] for r in rows],
        y=[r[1] for r in rows],
        theta=[r[2] for r in rows],
        gear=[int(r[3]) for r in rows],
        spacing=float(spacing),
    )


class _Bounded:
    """A cache over one ``LRUCache`` bounded by entries and bytes."""

    def __init__(self, max_entries: int, max_bytes: int) -> None:
        self._lru = LRUCache(max_entries, max_bytes)

    @property
    def lru(self) -> LRUCache:
        """The underlying LRU (for statistics)."""
        return self._lru


#: Bytes a decoded pose column element keeps beyond its encoding: a float object and its slot.
_COLUMN_ITEM_BYTES = 32


def entry_nbytes(entry: CachedPlan) -> int:
    """What a cached plan keeps, counted by the plan cache's byte bound: the encoded reply (its
    ``nbytes`` when made), the decoded reply's pose columns (x, y, theta: float objects), the
    planner's pose array, the outline's arrays and the pre-encoded parts made so far."""
    path = entry.reply.path
    columns = (len(path.x) + len(path.y) + len(path.theta)) * _COLUMN_ITEM_BYTES + len(path.gear) * 8
    outline = entry._outline
    arrays = entry.path_poses.nbytes + (outline.index.nbytes + outline.xy.nbytes if outline is not None else 0)
    raw = sum(len(a) + len(b) for a, b in entry._raw.values())
    return entry.nbytes + columns + arrays + raw


class PlanCache(_Bounded):
    """The fleet-wide cache of successful PlanReplies, shared by every plant of an instance."""

    def get(self, key: PlanKey) -> CachedPlan | None:
        """The cached plan for ``key`` or None."""
        return self._lru.get(key)

    def put(
        self, key: PlanKey, reply: PlanReply, poses: np.ndarray, under: frozenset[str] = frozenset()
    ) -> CachedPlan | None:
        """Cache an ``ok`` reply (stored with ``cache_hit=True`` and without per-request fields)
        with the planner's ``poses`` of its path, planned under the fleet-state items ``under``."""
        if reply.status != "ok" or self._lru.max_entries <= 0:
            return None
        stored = msgspec.structs.replace(reply, cache_hit=True, request_id=None, shared=False)
        entry = CachedPlan(stored, len(encode(stored, "msgpack")), poses, under=under)
        entry.raw_parts("msgpack", "none")
        entry.outline()  # here, on the planning thread, not when a fleet state arrives
        return entry if self._lru.put(key, entry, entry_nbytes(entry)) else None

    def invalidate_plant(self, plant: str, keep_version: str | None = None) -> int:
        """Drop the entries of ``plant`` except those of ``keep_version``; other plants stay."""
        return self._lru.remove_if(
            lambda key: key.plant == plant and key.plant_version != keep_version  # type: ignore[attr-defined]
        )


class _Flight:
    __slots__ = ("followers",)

    def __init__(self) -> None:
        self.followers: list[Any] = []


class SingleFlight:
    """At most one computation per key; later identical requests wait for it."""

    def __init__(self) -> None:
        self._flights: dict[Hashable, _Flight] = {}
        self._lock = threading.Lock()

    def join(self, key: Hashable, follower: Any) -> bool:
        """True if ``key`` is being computed (``follower`` was attached); False if the caller
        is now the leader and must call ``finish(key)`` when done."""
        with self._lock:
            flight = self._flights.get(key)
            if flight is None:
                self._flights[key] = _Flight()
                return False
            flight.followers.append(follower)
            return True

    def finish(self, key: Hashable) -> list[Any]:
        """End the computation of ``key``; returns the followers to answer."""
        with self._lock:
            flight = self._flights.pop(key, None)
        return flight.followers if flight else []

    def __len__(self) -> int:
        return len(self._flights)


#: Bytes one search motion keeps (a tuple of three numbers and its slot).
_MOTION_BYTES = 128


def _result_nbytes(result: Any, outline: PathOutline | None = None) -> int:
    """What a cached leg keeps: its pose array, its motions, its message, its outline's arrays
    and 256 bytes of the result and path objects."""
    path = getattr(result, "path", None)
    poses = getattr(path, "poses", None)
    size = int(getattr(poses, "nbytes", 0))
    motions = getattr(result, "motions", None)
    if motions and isinstance(motions[0], tuple | list):
        size += len(motions[0]) * _MOTION_BYTES
    if outline is not None:
        size += outline.index.nbytes + outline.xy.nbytes
    return size + 256 + sys.getsizeof(getattr(result, "message", ""))


@dataclass(eq=False)
class _Leg(_Outlined):
    """A cached leg and the fleet-state items it was planned under."""

    result: Any
    under: frozenset[str] = frozenset()
    _outline: PathOutline | None = None

    def poses(self, lo: int = 0, hi: int | None = None) -> np.ndarray:
        path = getattr(self.result, "path", None)
        poses = getattr(path, "poses", None)
        return np.zeros((0, 3)) if poses is None else poses[lo:hi, :3]


class LegCache(_Bounded):
    """Cache of Hybrid A* legs between fixed roadmap points, handed to ``plan_route`` as
    ``leg_cache``. One per plant version: a reload builds a new one. Keys come from the planner."""

    def get(self, key: Hashable) -> Any | None:
        """A cached SearchResult or None."""
        leg = self._lru.get(key)
        return None if leg is None else leg.result

    def put(self, key: Hashable, result: Any, under: frozenset[str] = frozenset()) -> None:
        """Store a SearchResult (only successful legs are worth keeping), planned under the
        fleet-state items ``under``."""
        status = getattr(result, "status", None)
        if getattr(status, "value", status) != "ok":
            return
        leg = _Leg(result, under)
        outline = leg.outline()  # on the planning thread, not when a fleet state arrives
        self._lru.put(key, leg, _result_nbytes(result, outline))

    def clear(self) -> int:
        """Drop every leg."""
        return self._lru.clear()


def new_leg_cache(settings: ServiceSettings) -> LegCache:
    """An empty leg cache sized by the settings (one per plant version)."""
    return LegCache(settings.leg_cache_max_entries, settings.leg_cache_max_bytes)


def warm_up(
    pairs: Iterable[tuple[Any, Any]],
    plan_one: Callable[[Any, Any], Any],
    *,
    total: int,
    workers: int = 1,
    stream: Any = None,
    label: str = "warm-up",
    show_progress: bool = True,
) -> tuple[int, int]:
    """Run ``plan_one(start, goal)`` for every pair on ``workers`` threads with a progress bar on
    ``stream`` (stderr by default; drawn only on a terminal). Returns (ok, failed) counts;
    ``plan_one`` returns a PlanReply; ``show_progress`` False: no bar at all."""
    from concurrent.futures import ThreadPoolExecutor

    from .progress import progress

    done = ok = 0
    lock = threading.Lock()
    bar = progress(total=total, desc=label, unit="plan", stream=stream, enabled=show_progress)

    def run(pair: tuple[Any, Any]) -> None:
        nonlocal done, ok
        reply = plan_one(*pair)
        with lock:
            done += 1
            ok += int(getattr(reply, "status", "") == "ok")
            bar.update(1)

    with bar, ThreadPoolExecutor(max_workers=max(1, workers)) as pool:
        list(pool.map(run, pairs))
    return ok, done - ok
