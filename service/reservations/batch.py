"""Checks and cuts shared by the stores: a grant's windows validated and sorted, and where each of
the granting vehicle's own windows ends once the grant is in (pure functions, no store)."""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import replace

from corridor.core.errors import InputError
from corridor.core.traffic.windows import Window
from corridor.service.reservations.conflict import GrantConflict


def checked_batch(vehicle: str, windows: Sequence[Window]) -> list[Window]:
    """``windows`` sorted by (resource, start); an ``InputError`` naming the window for a foreign
    vehicle or a bad interval, ``GrantConflict`` (holder: ``vehicle``) when two overlap."""
    if not vehicle:
        raise InputError("vehicle", vehicle, "a grant needs a vehicle id")
    for k, w in enumerate(windows):
        if w.vehicle != vehicle:
            raise InputError(f"windows[{k}].vehicle", w.vehicle, f"the grant is for vehicle {vehicle!r}")
        if not w.resource:
            raise InputError(f"windows[{k}].resource", w.resource, "a window needs a resource")
        if not (math.isfinite(w.start) and w.end > w.start) or math.isnan(w.end):
            raise InputError(f"windows[{k}]", (w.start, w.end), "needs a finite start before its end")
    ordered = sorted(windows, key=lambda w: (w.resource, w.start))
    for a, b in zip(ordered, ordered[1:], strict=False):
        if a.resource == b.resource and b.start < a.end:
            raise GrantConflict(vehicle, a.resource, a, b)
    return ordered


def first_starts(ordered: Sequence[Window]) -> dict[str, float]:
    """Per resource of a sorted batch, its first window's start."""
    firsts: dict[str, float] = {}
    for w in ordered:
        firsts.setdefault(w.resource, w.start)
    return firsts


def cut_own(own: Window, truncate_at: float, firsts: dict[str, float]) -> Window | None:
    """``own`` once the grant is in: unchanged, ended earlier, or None (dropped)."""
    cut = min(truncate_at, firsts.get(own.resource, math.inf))
    if own.end <= cut:
        return own
    if own.start >= cut:
        return None
    return replace(own, end=cut)


def shifted(own: Window, after: float, by: float) -> Window:
    """``own`` re-timed ``by`` seconds later from ``after`` on (see ``ReservationStore.shift``)."""
    if own.end <= after:
        return own
    if own.start >= after:
        return replace(own, start=own.start + by, end=own.end + by)
    return replace(own, end=own.end + by)


def released(own: Window, after: float | None) -> Window | None:
    """``own`` after a release from ``after`` on (None: all): kept, cut at ``after``, or None."""
    if after is None or own.start >= after:
        return None
    if own.end <= after:
        return own
    return replace(own, end=after)


def standing_plan(own: Iterable[Window]) -> str | None:
    """The plan id of a vehicle's open-ended windows (where it stands), None without any."""
    return next((w.plan_id for w in own if math.isinf(w.end)), None)


def checked_shift(after: float, by: float) -> None:
    """An ``InputError`` for a non-finite ``after`` or a negative or non-finite ``by``."""
    if not math.isfinite(after):
        raise InputError("after", after, "needs a finite time (s since the epoch)")
    if not (math.isfinite(by) and by >= 0):
        raise InputError("by", by, "a shift is a finite delay >= 0 s")
