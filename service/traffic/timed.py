"""Timed plan replies: a plan reply's sampled poses and parts given planned times (``path.t``,
``start_t``/``end_t``, ``depart_at``, ``arrive_at``, ``waits``) from its parts' time profiles
(the speed pieces of ``corridor.core.timing``) plus the waits of a schedule.

A wait is kept as the free-running drive time (s after departure, no waits) at which it happens,
so it maps onto the poses of any sampling of the same path."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import msgspec
import numpy as np

from corridor.schemas.wire import PathColumns, PathPart, PlanReply, WaitInfo

from ..cache import bounded_sample

if TYPE_CHECKING:
    from ..cache import CachedPlan

#: Two drive times this close (s) are the same instant (a wait at that pose).
SAME_TIME_S = 1e-6


@dataclass(frozen=True)
class DriveWait:
    """A wait of ``duration`` s at the pose the vehicle reaches ``drive_s`` seconds of driving
    after departure (free-running, without earlier waits)."""

    drive_s: float
    duration: float


def part_drive_times(parts: Sequence[PathPart], x: Sequence[float], y: Sequence[float]) -> np.ndarray:
    """Free-running drive time (s from departure) of every sampled pose ``x, y`` of a path whose
    parts' ``start``/``end`` index those poses: along each part its speed pieces, over the poses
    from the joint with the previous part (its pieces' lengths scaled to the sampled steps)."""
    n = len(x)
    out = np.zeros(n)
    if n == 0:
        return out
    xy = np.column_stack([np.asarray(x, float), np.asarray(y, float)])
    steps = np.hypot(*np.diff(xy, axis=0).T) if n > 1 else np.zeros(0)
    base = 0.0
    for part in parts:
        first, end = max(part.start - 1, 0), part.end
        if end <= first:
            continue
        cum = np.concatenate([[0.0], np.cumsum(steps[first : end - 1])])
        out[first:end] = base + drive_time_at(part, cum)
        base += part.duration
    return out


def drive_time_at(part: PathPart, along: np.ndarray) -> np.ndarray:
    """Drive time (s from the part's start) at each distance ``along`` its sampled poses (the
    last one being its end): its speed pieces, scaled to the sampled length."""
    pieces = part.speeds
    if not pieces or len(along) == 0 or along[-1] <= 0:
        return np.zeros(len(along))
    lengths = np.array([p.length for p in pieces], float)
    times = lengths / np.array([p.speed for p in pieces], float)
    knots_s = np.concatenate([[0.0], np.cumsum(lengths)])
    knots_t = np.concatenate([[0.0], np.cumsum(times)])
    scale = knots_s[-1] / along[-1] if along[-1] > 0 else 1.0
    return np.interp(along * scale, knots_s, knots_t)


def part_drive_bounds(parts: Sequence[PathPart]) -> list[tuple[float, float]]:
    """(start, end) free-running drive times of every part."""
    bounds, at = [], 0.0
    for part in parts:
        bounds.append((at, at + part.duration))
        at += part.duration
    return bounds


def waited(drive: float, waits: Sequence[DriveWait], at_start: bool) -> float:
    """Seconds waited before drive time ``drive``: every wait earlier than it, and one at it when
    ``at_start`` (the vehicle leaves the pose after the wait there)."""
    return float(sum(w.duration for w in waits if w.drive_s < drive - SAME_TIME_S
                     or (at_start and abs(w.drive_s - drive) <= SAME_TIME_S)))


def timed_reply(reply: PlanReply, path: PathColumns, parts: list[PathPart], depart_at: float,
                waits: Sequence[DriveWait] = (), **changes: object) -> PlanReply:
    """``reply`` with ``path``/``parts`` (its sampled poses, possibly none, and parts indexing
    them) timed for a vehicle standing at its start from ``depart_at``, with ``waits``:
    ``path.t`` (when the vehicle leaves each pose: after the wait there, if any), the parts'
    ``start_t``/``end_t``, ``depart_at`` (when it leaves the start), ``arrive_at`` and ``waits``."""
    drive = part_drive_times(parts, path.x, path.y)
    times = [depart_at + float(d) + waited(float(d), waits, True) for d in drive]
    timed_parts = []
    for part, (a, b) in zip(parts, part_drive_bounds(parts), strict=True):
        timed_parts.append(msgspec.structs.replace(
            part, start_t=depart_at + a + waited(a, waits, True), end_t=depart_at + b + waited(b, waits, False)))
    info = []
    for w in waits:
        index = int(np.searchsorted(drive, w.drive_s - SAME_TIME_S)) if len(drive) else 0
        index = min(index, max(len(drive) - 1, 0))
        x, y, th = (path.x[index], path.y[index], path.theta[index]) if len(drive) else (0.0, 0.0, 0.0)
        start = depart_at + w.drive_s + waited(w.drive_s, waits, False)
        info.append(WaitInfo(index=index, x=x, y=y, theta=th, start=start, duration=w.duration))
    total = sum(p.duration for p in parts)
    arrive = depart_at + total + waited(total, waits, True)
    timed_path = msgspec.structs.replace(path, t=times)
    return msgspec.structs.replace(reply, path=timed_path, parts=timed_parts,
                                   depart_at=depart_at + waited(0.0, waits, True), arrive_at=arrive, waits=info,
                                   **changes)


@dataclass(frozen=True)
class TimedFields:
    """What makes a plan reply timed: its departure, its waits, and for a reserved plan the
    ``plan_id`` its windows are held under."""

    depart_at: float
    waits: tuple[DriveWait, ...] = ()
    reserved: bool = False
    plan_id: str = ""


def sampled_plan(entry: CachedPlan, poses: str, spacing: float | None) -> tuple[PathColumns, list[PathPart]]:
    """The decoded path columns and parts of a cached plan with the poses a request asks for
    (as ``CachedPlan.raw_parts`` encodes them)."""
    at = entry.spacing_for(poses, spacing)
    parts = entry.reply.parts
    if at is None:
        return PathColumns(), [msgspec.structs.replace(p, start=0, end=0) for p in parts]
    if at == entry.reply.spacing or not parts:
        return entry.reply.path, list(parts)
    rows, ranges = bounded_sample(parts, at)
    columns = PathColumns(x=[r[0] for r in rows], y=[r[1] for r in rows], theta=[r[2] for r in rows],
                          gear=[int(r[3]) for r in rows], spacing=float(at))
    return columns, [msgspec.structs.replace(p, start=a, end=b) for p, (a, b) in zip(parts, ranges, strict=True)]


def timed_shell(entry: CachedPlan, fields: TimedFields, poses: str, spacing: float | None,
                **changes: object) -> PlanReply:
    """The timed reply of a cached plan for a request (``changes``: its per-request fields)."""
    path, parts = sampled_plan(entry, poses, spacing)
    return timed_reply(entry.reply, path, parts, fields.depart_at, fields.waits,
                       reserved=fields.reserved, plan_id=fields.plan_id, **changes)
