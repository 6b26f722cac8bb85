"""The embedded reservation store: one instance's windows in process (per plant, per resource a
list sorted by start, one lock; a grant goes in whole or not at all) with write-through
persistence in SQLite (the standard library's ``sqlite3``, WAL, one transaction per change), so a
restart reads back every window it granted, open-ended ones (``math.inf``) included."""

from __future__ import annotations

import bisect
import contextlib
import math
import sqlite3
import threading
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path

from corridor.core.traffic.windows import Window
from corridor.service.reservations.batch import (
    checked_batch,
    checked_shift,
    cut_own,
    first_starts,
    released,
    shifted,
    standing_plan,
)
from corridor.service.reservations.conflict import UNCHECKED, AlreadyGranted, GrantConflict, StaleGrant, Unchecked
from corridor.service.reservations.receipts import Receipt

SCHEMA = """
CREATE TABLE IF NOT EXISTS reservations (
    plant TEXT NOT NULL, resource TEXT NOT NULL, vehicle TEXT NOT NULL, plan_id TEXT NOT NULL,
    start_t REAL NOT NULL, end_t REAL NOT NULL
);
CREATE INDEX IF NOT EXISTS reservations_vehicle ON reservations (plant, vehicle);
CREATE INDEX IF NOT EXISTS reservations_row ON reservations (plant, vehicle, resource, start_t);
CREATE TABLE IF NOT EXISTS receipts (
    plant TEXT NOT NULL, vehicle TEXT NOT NULL, receipt TEXT NOT NULL, PRIMARY KEY (plant, vehicle)
);
"""
COLUMNS = "plant, resource, vehicle, plan_id, start_t, end_t"


def _start(w: Window) -> float:
    return w.start


class _Plant:
    """One plant's windows: per resource sorted by start (disjoint), per vehicle a set; and per
    resource its open-ended window (at most one: they are disjoint), with an upper bound of every
    finite window's end, so a read of the open-ended windows alone (a stand check) needs no
    search of the lists."""

    def __init__(self) -> None:
        self.by_resource: dict[str, list[Window]] = {}
        self.by_vehicle: dict[str, set[Window]] = {}
        self.open_ended: dict[str, Window] = {}
        self.finite_ends_below = -math.inf  # no finite window ends after it (never lowered)

    def add(self, w: Window) -> None:
        bisect.insort(self.by_resource.setdefault(w.resource, []), w, key=_start)
        self.by_vehicle.setdefault(w.vehicle, set()).add(w)
        if math.isinf(w.end):
            self.open_ended[w.resource] = w
        elif w.end > self.finite_ends_below:
            self.finite_ends_below = w.end

    def open_ended_on(self, resources: Iterable[str], exclude_vehicle: str | None) -> dict[str, list[Window]]:
        """Per resource (each one a key), its open-ended window unless ``exclude_vehicle``'s."""
        found: dict[str, list[Window]] = {r: [] for r in resources}
        held = self.open_ended
        for r in held.keys() & found.keys():
            if held[r].vehicle != exclude_vehicle:
                found[r] = [held[r]]
        return found

    def remove(self, w: Window) -> None:
        lst = self.by_resource[w.resource]
        i = bisect.bisect_left(lst, w.start, key=_start)
        while lst[i] != w:
            i += 1
        del lst[i]
        if not lst:
            del self.by_resource[w.resource]
        if math.isinf(w.end) and self.open_ended.get(w.resource) == w:
            del self.open_ended[w.resource]
        own = self.by_vehicle[w.vehicle]
        own.discard(w)
        if not own:
            del self.by_vehicle[w.vehicle]

    def holder(self, w: Window, changed: dict[Window, Window | None]) -> Window | None:
        """A window overlapping ``w`` once ``changed`` (the vehicle's own windows: replaced or
        dropped) applies; None when ``w`` fits."""
        lst = self.by_resource.get(w.resource, [])
        j = bisect.bisect_left(lst, w.end, key=_start) - 1
        while j >= 0 and lst[j].end > w.start:  # disjoint and sorted: ends rise with starts
            other = changed.get(lst[j], lst[j])
            if other is not None and other.end > w.start:
                return other
            j -= 1
        return None


class EmbeddedStore:
    """``ReservationStore`` in process, persisted in the SQLite file ``path`` (None: memory only)."""

    def __init__(self, path: Path | None) -> None:
        if path is not None:
            path.parent.mkdir(parents=True, exist_ok=True)
        self._db = sqlite3.connect(":memory:" if path is None else str(path), check_same_thread=False,
                                   isolation_level=None)
        self._db.execute("PRAGMA journal_mode=WAL")
        self._db.execute("PRAGMA synchronous=NORMAL")  # a process crash loses no commit (docs/fleet.md)
        self._db.executescript(SCHEMA)
        self._lock = threading.RLock()
        self._plants: dict[str, _Plant] = {}
        for plant, resource, vehicle, plan_id, start, end in self._db.execute(f"SELECT {COLUMNS} FROM reservations"):
            self._plant(plant).add(Window(vehicle, resource, float(start), float(end), plan_id))
        self._receipts: dict[tuple[str, str], Receipt] = {}
        for plant, vehicle, text in self._db.execute("SELECT plant, vehicle, receipt FROM receipts"):
            if (kept := Receipt.from_json(text)) is not None:
                self._receipts[(plant, vehicle)] = kept

    def _plant(self, plant: str) -> _Plant:
        if plant not in self._plants:
            self._plants[plant] = _Plant()
        return self._plants[plant]

    def _write(self, plant: str, vehicle: str, removed: Iterable[Window], added: Iterable[Window],
               receipt: Receipt | None = None) -> None:
        """One transaction: the rows of ``vehicle``'s windows ``removed`` deleted (a vehicle's
        windows on one resource are disjoint: vehicle, resource and start name a row), ``added``
        inserted, and the receipt of its grant (when given) kept."""
        with self._transaction():
            self._db.executemany("DELETE FROM reservations WHERE plant = ? AND vehicle = ? AND resource = ? "
                                 "AND start_t = ?", [(plant, vehicle, w.resource, w.start) for w in removed])
            self._db.executemany(f"INSERT INTO reservations ({COLUMNS}) VALUES (?, ?, ?, ?, ?, ?)",
                                 [(plant, w.resource, vehicle, w.plan_id, w.start, w.end) for w in added])
            if receipt is not None:
                self._db.execute("INSERT OR REPLACE INTO receipts (plant, vehicle, receipt) VALUES (?, ?, ?)",
                                 (plant, vehicle, receipt.to_json()))

    @contextlib.contextmanager
    def _transaction(self) -> Iterator[None]:
        """BEGIN IMMEDIATE ... COMMIT, rolled back when the block raises."""
        self._db.execute("BEGIN IMMEDIATE")
        try:
            yield
        except BaseException:
            self._db.execute("ROLLBACK")
            raise
        self._db.execute("COMMIT")

    def windows_on(
        self, plant: str, resources: Iterable[str], after: float, exclude_vehicle: str | None = None
    ) -> dict[str, list[Window]]:
        with self._lock:
            state = self._plant(plant)
            if after == math.inf:
                return {r: [] for r in resources}
            if after >= state.finite_ends_below:  # only open-ended windows end after it
                return state.open_ended_on(resources, exclude_vehicle)
            found: dict[str, list[Window]] = {}
            for r in resources:
                lst = state.by_resource.get(r, [])
                # ends rise with starts: the first window ending after `after` starts the answer
                i = bisect.bisect_right(lst, after, key=lambda w: w.end)
                found[r] = [w for w in lst[i:] if w.vehicle != exclude_vehicle]
            return found

    def open_ended(self, plant: str, resources: frozenset[str] | set[str],
                   exclude_vehicle: str | None = None) -> dict[str, Window]:
        """The open-ended window on each of ``resources`` that has one, but ``exclude_vehicle``'s
        (the stand check's read: only the held resources are keys)."""
        with self._lock:
            held = self._plant(plant).open_ended
            return {r: held[r] for r in resources.intersection(held) if held[r].vehicle != exclude_vehicle}

    def grant(self, plant: str, vehicle: str, windows: Sequence[Window], truncate_at: float,
              standing: str | None | Unchecked = UNCHECKED, receipt: Receipt | None = None) -> None:
        ordered = checked_batch(vehicle, windows)
        firsts = first_starts(ordered)
        with self._lock:
            state = self._plant(plant)
            own = state.by_vehicle.get(vehicle, set())
            if not isinstance(standing, Unchecked):
                found = standing_plan(own)
                if found != standing:
                    earlier = self._receipts.get((plant, vehicle))
                    if receipt is not None and earlier is not None and earlier.request == receipt.request \
                            and earlier.plan_id == found:
                        raise AlreadyGranted(vehicle, standing, earlier)
                    raise StaleGrant(vehicle, standing, found)
            changed = {w: cut_own(w, truncate_at, firsts) for w in own}
            changed = {w: c for w, c in changed.items() if c != w}
            for w in ordered:
                holder = state.holder(w, changed)
                if holder is not None:
                    raise GrantConflict(holder.vehicle, holder.resource, holder, w)
            self._write(plant, vehicle, changed, [c for c in changed.values() if c is not None] + ordered, receipt)
            self._apply(state, changed, ordered)
            if receipt is not None:
                self._receipts[(plant, vehicle)] = receipt

    def receipt(self, plant: str, vehicle: str) -> Receipt | None:
        with self._lock:
            return self._receipts.get((plant, vehicle))

    @staticmethod
    def _apply(state: _Plant, changed: dict[Window, Window | None], added: Iterable[Window]) -> None:
        for old in changed:
            state.remove(old)
        for new in [c for c in changed.values() if c is not None] + list(added):
            state.add(new)

    def release(self, plant: str, vehicle: str, after: float | None = None) -> int:
        with self._lock:
            state = self._plant(plant)
            own = state.by_vehicle.get(vehicle, set())
            changed = {w: released(w, after) for w in own}
            changed = {w: c for w, c in changed.items() if c != w}
            if changed:
                self._write(plant, vehicle, changed, [c for c in changed.values() if c is not None])
                self._apply(state, changed, ())
            return len(changed)

    def shift(self, plant: str, vehicle: str, after: float, by: float) -> list[Window]:
        checked_shift(after, by)
        with self._lock:
            state = self._plant(plant)
            own = state.by_vehicle.get(vehicle, set())
            moved = {w: shifted(w, after, by) for w in own}
            moved = {w: m for w, m in moved.items() if m != w}
            dropped: dict[Window, Window | None] = dict.fromkeys(moved, None)  # checked without their old selves
            for new in sorted(moved.values(), key=lambda w: (w.resource, w.start)):
                holder = state.holder(new, dropped)
                if holder is not None:
                    raise GrantConflict(holder.vehicle, holder.resource, holder, new)
            if moved:
                self._write(plant, vehicle, moved, moved.values())
                self._apply(state, dropped, moved.values())
            return sorted(moved.values(), key=lambda w: (w.start, w.resource))

    def trim(self, plant: str, vehicle: str, before: float) -> int:
        with self._lock:
            state = self._plant(plant)
            own = state.by_vehicle.get(vehicle, set())
            left = [w for w in own if w.end <= before]
            if left:
                self._write(plant, vehicle, left, ())
                self._apply(state, dict.fromkeys(left), ())
            return len(left)

    def expire(self, plant: str, before: float) -> int:
        with self._lock:
            state = self._plant(plant)
            old = [w for lst in state.by_resource.values() for w in lst if w.end <= before]
            if old:
                with self._transaction():
                    self._db.execute("DELETE FROM reservations WHERE plant = ? AND end_t <= ?", (plant, before))
                self._apply(state, dict.fromkeys(old), ())
            return len(old)

    def active(self, plant: str, now: float) -> list[Window]:
        with self._lock:
            state = self._plant(plant)
            found = [w for lst in state.by_resource.values() for w in lst if w.end > now]
        return sorted(found, key=lambda w: (w.vehicle, w.start, w.resource))

    def vehicles(self, plant: str) -> dict[str, Window]:
        with self._lock:
            state = self._plant(plant)
            return {v: max(ws, key=lambda w: (w.end, w.start, w.resource)) for v, ws in state.by_vehicle.items()}

    def close(self) -> None:
        with self._lock:
            self._db.close()

