"""The PostgreSQL reservation store, shared by every instance serving a plant: one table whose
exclusion constraint (``btree_gist``: ``EXCLUDE USING gist (resource WITH =, plant WITH =, span WITH
&&)``; resource first: a GiST index splits on its first column, and a site has few plants) makes
the database refuse any overlapping window on a resource, whichever instance asks and whatever
dies mid-grant; each grant is one transaction. Needs ``psycopg`` 3 (the ``reservations``
extra), imported only when such a store is opened. A pool of at most ``POOL_SIZE`` connections
(each operation borrows one), opened again after the server restarts or the connection breaks
(an operation is retried once on a new connection)."""

from __future__ import annotations

import queue
import random
import threading
import time
from collections.abc import Callable, Iterable, Sequence
from typing import Any, TypeVar

from corridor.core.errors import InputError
from corridor.core.traffic.windows import Window
from corridor.service.reservations.batch import checked_batch, checked_shift, first_starts
from corridor.service.reservations.conflict import UNCHECKED, AlreadyGranted, GrantConflict, StaleGrant, Unchecked
from corridor.service.reservations.receipts import Receipt

TABLE = "corridor_reservations"
RECEIPTS = "corridor_receipts"  # each vehicle's last grant (receipts.Receipt as JSON)
RANGE = "corridor_timerange"  # a range of float8 seconds since the epoch, '[)'
SCHEMA = f"""
SELECT pg_advisory_xact_lock(25250025);
CREATE EXTENSION IF NOT EXISTS btree_gist;
DO $$ BEGIN
    CREATE TYPE {RANGE} AS RANGE (subtype = float8, subtype_diff = float8mi);
EXCEPTION WHEN duplicate_object THEN NULL; END $$;
CREATE TABLE IF NOT EXISTS {TABLE} (
    plant text NOT NULL, resource text NOT NULL, vehicle text NOT NULL, plan_id text NOT NULL DEFAULT '',
    start_t float8 NOT NULL, end_t float8 NOT NULL CHECK (start_t < end_t),
    span {RANGE} GENERATED ALWAYS AS ({RANGE}(start_t, end_t, '[)')) STORED,
    CONSTRAINT {TABLE}_no_overlap EXCLUDE USING gist (resource WITH =, plant WITH =, span WITH &&)
        DEFERRABLE INITIALLY IMMEDIATE  -- checked per statement: a shift moves a vehicle's windows together
);
-- a vehicle's windows by end: a grant, trim or release touches only those ending after its time,
-- not every window the vehicle ever held (the plain (plant, vehicle) index made grants scan them all)
CREATE INDEX IF NOT EXISTS {TABLE}_vehicle_end ON {TABLE} (plant, vehicle, end_t);
DROP INDEX IF EXISTS {TABLE}_vehicle;
CREATE INDEX IF NOT EXISTS {TABLE}_resource ON {TABLE} (plant, resource, end_t);
CREATE TABLE IF NOT EXISTS {RECEIPTS} (
    plant text NOT NULL, vehicle text NOT NULL, receipt text NOT NULL, PRIMARY KEY (plant, vehicle)
);
"""
COLUMNS = "vehicle, resource, start_t, end_t, plan_id"
#: Connections one store (one instance) keeps open at most: threads beyond wait for one. The
#: server's limit (max_connections, 100 by default) is shared by every instance.
POOL_SIZE = 8
#: How often a grant or shift is tried when the database breaks a deadlock between two grants or
#: the holder of a refused window is gone before it could be named.
ATTEMPTS = 8
T = TypeVar("T")


def _psycopg() -> Any:
    try:
        import psycopg
    except ImportError as exc:
        raise InputError("reservations", "postgresql://...",
                         "the PostgreSQL store needs psycopg 3: pip install 'corridor[reservations]'") from exc
    return psycopg


def _window(row: Sequence[Any]) -> Window:
    return Window(row[0], row[1], float(row[2]), float(row[3]), row[4])


class PostgresStore:
    """``ReservationStore`` on the PostgreSQL database at ``url`` (creates its schema on open)."""

    def __init__(self, url: str, connect_timeout: float = 5.0, application_name: str = "corridor") -> None:
        self._pg = _psycopg()
        self._url = url
        self._options = {"connect_timeout": max(1, round(connect_timeout)), "application_name": application_name}
        self._idle: queue.LifoQueue[Any] = queue.LifoQueue()
        self._all: list[Any] = []
        self._lock = threading.Lock()
        try:
            self._run(lambda conn: conn.execute(SCHEMA), in_transaction=True)
        except self._pg.OperationalError as exc:
            raise InputError("reservations", url, f"cannot open the PostgreSQL store: {exc}") from exc

    def _borrow(self) -> Any:
        """An idle connection, a new one while fewer than POOL_SIZE are open, else the next one
        given back (the server's connection limit is shared by every instance)."""
        try:
            return self._idle.get_nowait()
        except queue.Empty:
            pass
        with self._lock:
            opened = len(self._all) < POOL_SIZE
            if opened:
                self._all.append(None)  # a slot, filled below
        if not opened:
            return self._idle.get(timeout=self._options["connect_timeout"] * 6)
        try:
            conn = self._pg.connect(self._url, autocommit=True, **self._options)
        except BaseException:
            with self._lock:
                self._all.remove(None)
            raise
        with self._lock:
            self._all[self._all.index(None)] = conn
        return conn

    def _give_back(self, conn: Any) -> None:
        if conn.closed or conn.broken:
            with self._lock:
                if conn in self._all:
                    self._all.remove(conn)
            conn.close()
            return
        self._idle.put(conn)

    def _drop_idle(self) -> None:
        """Close the idle connections (new ones are opened as needed)."""
        while True:
            try:
                conn = self._idle.get_nowait()
            except queue.Empty:
                return
            with self._lock:
                self._all.remove(conn)
            conn.close()

    def _run(self, work: Callable[[Any], T], in_transaction: bool = False) -> T:
        """``work(connection)`` on a pooled connection (in one transaction with
        ``in_transaction``), again on a new connection when that one broke (server restart)."""
        def call(conn: Any) -> T:
            if not in_transaction:
                return work(conn)
            with conn.transaction():
                return work(conn)

        conn = self._borrow()
        try:
            return call(conn)
        except self._pg.OperationalError:
            if not conn.closed and not conn.broken:
                raise
            self._give_back(conn)
            self._drop_idle()  # after a server restart every idle one is broken too
            conn = self._borrow()
            return call(conn)
        finally:
            self._give_back(conn)

    def _retried(self, work: Callable[[Any], T], in_transaction: bool = False) -> T:
        """``work`` retried when the database aborts it to break a deadlock: every write, since a
        grant's exclusion check waits on any transaction that inserted or deleted a row it overlaps
        (an expiry or a release of another vehicle included) while that one may wait on the grant's
        rows. The back-off is jittered so the two do not meet again in step."""
        errors = self._pg.errors
        for attempt in range(ATTEMPTS):
            try:
                return self._run(work, in_transaction)
            except (errors.DeadlockDetected, errors.SerializationFailure):
                if attempt == ATTEMPTS - 1:
                    raise
                time.sleep(random.uniform(0.002, 0.01) * (attempt + 1))
        raise AssertionError("unreachable")

    def _holder(self, conn: Any, plant: str, vehicle: str, windows: Sequence[Window]) -> GrantConflict | None:
        """The conflict naming another vehicle's window overlapping one of ``windows``."""
        row = conn.execute(
            f"SELECT r.vehicle, r.resource, r.start_t, r.end_t, r.plan_id, f.s, f.e FROM {TABLE} r"
            f" JOIN unnest(%s::text[], %s::float8[], %s::float8[]) AS f(resource, s, e)"
            f" ON r.resource = f.resource AND r.span && {RANGE}(f.s, f.e, '[)')"
            " WHERE r.plant = %s AND r.vehicle <> %s ORDER BY f.s LIMIT 1",
            ([w.resource for w in windows], [w.start for w in windows], [w.end for w in windows], plant, vehicle),
        ).fetchone()
        if row is None:
            return None
        asked = Window(vehicle, row[1], float(row[5]), float(row[6]))
        return GrantConflict(row[0], row[1], _window(row), asked)

    def _refusing(self, plant: str, vehicle: str, windows: Sequence[Window], work: Callable[[Any], T]) -> T:
        """``work`` in one transaction; an exclusion violation becomes ``GrantConflict`` naming the
        holder (the work is tried again when the holder is gone by the time it is looked up)."""
        violation = self._pg.errors.ExclusionViolation

        for _ in range(ATTEMPTS):
            try:
                return self._retried(work, in_transaction=True)
            except violation:
                conflict = self._run(lambda conn: self._holder(conn, plant, vehicle, windows))
                if conflict is not None:
                    raise conflict from None
        raise GrantConflict(vehicle, windows[0].resource, windows[0])  # refused each time, holder never seen

    def windows_on(
        self, plant: str, resources: Iterable[str], after: float, exclude_vehicle: str | None = None
    ) -> dict[str, list[Window]]:
        names = list(dict.fromkeys(resources))
        rows = self._run(lambda conn: conn.execute(
            f"SELECT {COLUMNS} FROM {TABLE} WHERE plant = %s AND resource = ANY(%s)"
            " AND end_t > %s AND vehicle IS DISTINCT FROM %s ORDER BY start_t",
            (plant, names, after, exclude_vehicle),
        ).fetchall())
        found: dict[str, list[Window]] = {r: [] for r in names}
        for row in rows:
            found[row[1]].append(_window(row))
        return found

    def grant(self, plant: str, vehicle: str, windows: Sequence[Window], truncate_at: float,
              standing: str | None | Unchecked = UNCHECKED, receipt: Receipt | None = None) -> None:
        ordered = checked_batch(vehicle, windows)
        firsts = first_starts(ordered)
        cut_resources, cut_at = list(firsts), list(firsts.values())

        def work(conn: Any) -> None:
            own = "plant = %s AND vehicle = %s"
            if not isinstance(standing, Unchecked):
                # one grant per vehicle at a time (until commit), then where it stands now
                conn.execute("SELECT pg_advisory_xact_lock(hashtext(%s))", (f"{plant}\x1f{vehicle}",))
                row = conn.execute(f"SELECT plan_id FROM {TABLE} WHERE {own} AND end_t = 'infinity'::float8 LIMIT 1",
                                   (plant, vehicle)).fetchone()
                found = row[0] if row is not None else None
                if found != standing:
                    earlier = self._receipt(conn, plant, vehicle)
                    if receipt is not None and earlier is not None and earlier.request == receipt.request \
                            and earlier.plan_id == found:
                        raise AlreadyGranted(vehicle, standing, earlier)
                    raise StaleGrant(vehicle, standing, found)
            conn.execute(f"DELETE FROM {TABLE} WHERE {own} AND end_t > %s AND start_t >= %s",
                         (plant, vehicle, truncate_at, truncate_at))
            conn.execute(f"UPDATE {TABLE} SET end_t = %s WHERE {own} AND end_t > %s",
                         (truncate_at, plant, vehicle, truncate_at))
            if not ordered:
                return
            cuts = "unnest(%s::text[], %s::float8[]) AS f(resource, s)"
            earliest = min(cut_at)  # every row either statement touches ends after it (the index's range)
            conn.execute(f"DELETE FROM {TABLE} r USING {cuts} WHERE r.plant = %s AND r.vehicle = %s AND r.end_t > %s"
                         " AND r.resource = f.resource AND r.start_t >= f.s",
                         (cut_resources, cut_at, plant, vehicle, earliest))
            conn.execute(f"UPDATE {TABLE} r SET end_t = f.s FROM {cuts} WHERE r.plant = %s AND r.vehicle = %s"
                         " AND r.end_t > %s AND r.resource = f.resource AND r.end_t > f.s",
                         (cut_resources, cut_at, plant, vehicle, earliest))
            with conn.cursor() as cur, cur.copy(
                f"COPY {TABLE} (plant, resource, vehicle, plan_id, start_t, end_t) FROM STDIN"
            ) as copy:
                for w in ordered:
                    copy.write_row((plant, w.resource, vehicle, w.plan_id, w.start, w.end))
            if receipt is not None:
                conn.execute(f"INSERT INTO {RECEIPTS} (plant, vehicle, receipt) VALUES (%s, %s, %s)"
                             " ON CONFLICT (plant, vehicle) DO UPDATE SET receipt = EXCLUDED.receipt",
                             (plant, vehicle, receipt.to_json()))

        self._refusing(plant, vehicle, ordered, work)

    @staticmethod
    def _receipt(conn: Any, plant: str, vehicle: str) -> Receipt | None:
        row = conn.execute(f"SELECT receipt FROM {RECEIPTS} WHERE plant = %s AND vehicle = %s",
                           (plant, vehicle)).fetchone()
        return Receipt.from_json(row[0]) if row is not None else None

    def receipt(self, plant: str, vehicle: str) -> Receipt | None:
        return self._run(lambda conn: self._receipt(conn, plant, vehicle))

    def release(self, plant: str, vehicle: str, after: float | None = None) -> int:
        def work(conn: Any) -> int:
            if after is None:
                return conn.execute(f"DELETE FROM {TABLE} WHERE plant = %s AND vehicle = %s",
                                    (plant, vehicle)).rowcount
            gone = conn.execute(f"DELETE FROM {TABLE} WHERE plant = %s AND vehicle = %s AND end_t > %s"
                                " AND start_t >= %s", (plant, vehicle, after, after)).rowcount
            return gone + conn.execute(f"UPDATE {TABLE} SET end_t = %s WHERE plant = %s AND vehicle = %s"
                                       " AND end_t > %s", (after, plant, vehicle, after)).rowcount

        return self._retried(work, in_transaction=True)

    def shift(self, plant: str, vehicle: str, after: float, by: float) -> list[Window]:
        checked_shift(after, by)
        if by == 0:
            return []
        moved = [_window(r) for r in self._run(lambda conn: conn.execute(
            f"SELECT {COLUMNS} FROM {TABLE} WHERE plant = %s AND vehicle = %s AND end_t > %s"
            " ORDER BY start_t, resource",
            (plant, vehicle, after)).fetchall())]
        asked = [Window(vehicle, w.resource, w.start + by if w.start >= after else w.start, w.end + by, w.plan_id)
                 for w in moved]

        def work(conn: Any) -> list[Window]:
            rows = conn.execute(
                f"UPDATE {TABLE} SET start_t = CASE WHEN start_t >= %s THEN start_t + %s ELSE start_t END,"
                f" end_t = end_t + %s WHERE plant = %s AND vehicle = %s AND end_t > %s RETURNING {COLUMNS}",
                (after, by, by, plant, vehicle, after),
            ).fetchall()
            return sorted((_window(r) for r in rows), key=lambda w: (w.start, w.resource))

        return self._refusing(plant, vehicle, asked, work) if asked else []

    def windows_on_vehicle(self, plant: str, vehicle: str) -> list[Window]:
        """All of ``vehicle``'s windows, by start."""
        return [_window(r) for r in self._run(lambda conn: conn.execute(
            f"SELECT {COLUMNS} FROM {TABLE} WHERE plant = %s AND vehicle = %s ORDER BY start_t, resource",
            (plant, vehicle)).fetchall())]

    def trim(self, plant: str, vehicle: str, before: float) -> int:
        return self._retried(lambda conn: conn.execute(
            f"DELETE FROM {TABLE} WHERE plant = %s AND vehicle = %s AND end_t <= %s",
            (plant, vehicle, before)).rowcount)

    def expire(self, plant: str, before: float) -> int:
        return self._retried(lambda conn: conn.execute(
            f"DELETE FROM {TABLE} WHERE plant = %s AND end_t <= %s", (plant, before)).rowcount)

    def active(self, plant: str, now: float) -> list[Window]:
        return [_window(r) for r in self._run(lambda conn: conn.execute(
            f"SELECT {COLUMNS} FROM {TABLE} WHERE plant = %s AND end_t > %s ORDER BY vehicle, start_t, resource",
            (plant, now)).fetchall())]

    def vehicles(self, plant: str) -> dict[str, Window]:
        rows = self._run(lambda conn: conn.execute(
            f"SELECT DISTINCT ON (vehicle) {COLUMNS} FROM {TABLE} WHERE plant = %s"
            " ORDER BY vehicle, end_t DESC, start_t DESC, resource DESC", (plant,)).fetchall())
        return {r[0]: _window(r) for r in rows}

    def close(self) -> None:
        with self._lock:
            for conn in self._all:
                if conn is not None:
                    conn.close()
            self._all.clear()
