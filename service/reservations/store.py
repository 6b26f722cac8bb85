"""The reservation store's contract (``ReservationStore``), its conflict error and ``open_store``,
which picks the embedded store (in process, persisted in SQLite) or PostgreSQL from a URL.

Windows are half-open, ``[start, end)``: a window ending at t and another starting at t do not
overlap (PostgreSQL's ``&&`` on ``'[)'`` ranges); ``end`` may be ``math.inf`` (an open-ended stand).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Protocol

from corridor.core.errors import InputError
from corridor.core.traffic.windows import Window
from corridor.service.reservations.conflict import UNCHECKED, AlreadyGranted, GrantConflict, StaleGrant, Unchecked
from corridor.service.reservations.receipts import Receipt

__all__ = ["UNCHECKED", "AlreadyGranted", "GrantConflict", "Receipt", "ReservationStore", "StaleGrant", "open_store"]


class ReservationStore(Protocol):
    """Granted windows per plant; every method is safe to call from several threads."""

    def windows_on(
        self, plant: str, resources: Iterable[str], after: float, exclude_vehicle: str | None = None
    ) -> dict[str, list[Window]]:
        """Per asked resource (each one a key, maybe empty), the windows ending after ``after``,
        sorted by start, without ``exclude_vehicle``'s."""
        ...

    def grant(self, plant: str, vehicle: str, windows: Sequence[Window], truncate_at: float,
              standing: str | None | Unchecked = UNCHECKED, receipt: Receipt | None = None) -> None:
        """One transaction: ``vehicle``'s own windows ending after ``truncate_at`` end there (deleted
        when they start at or after it), and its own windows on a resource of ``windows`` end where
        its first new window there starts; then ``windows`` are inserted. Raises ``GrantConflict``
        naming the holder, changing nothing, when a window overlaps another vehicle's. With
        ``standing`` (a plan id, or None: nowhere), raises ``StaleGrant``, changing nothing, unless
        the vehicle's open-ended windows are that plan's (checked in the same transaction, one
        grant per vehicle at a time: a re-sent request's second grant never replaces the first).
        With ``receipt``, it is kept as the vehicle's last grant in the same transaction, and a
        stand check that fails because the vehicle stands by the plan of an earlier grant of the
        same request (``receipt.request``) raises ``AlreadyGranted`` carrying that receipt."""
        ...

    def receipt(self, plant: str, vehicle: str) -> Receipt | None:
        """The receipt of ``vehicle``'s last grant made with one (None: none kept)."""
        ...

    def release(self, plant: str, vehicle: str, after: float | None = None) -> int:
        """Cancel: drop ``vehicle``'s windows (from ``after`` on: those starting at or after it go,
        one spanning it ends there); returns how many windows were dropped or cut."""
        ...

    def shift(self, plant: str, vehicle: str, after: float, by: float) -> list[Window]:
        """Re-time a late vehicle: its windows starting at or after ``after`` move ``by`` seconds
        later, one spanning ``after`` ends ``by`` later; returns the changed windows. Raises
        ``GrantConflict`` (nothing changed) when a moved window overlaps another vehicle's."""
        ...

    def trim(self, plant: str, vehicle: str, before: float) -> int:
        """Progress: drop ``vehicle``'s windows ending at or before ``before`` (the planned time of
        the point it reported: it has left those resources); returns how many."""
        ...

    def expire(self, plant: str, before: float) -> int:
        """Drop the windows ending at or before ``before``; returns how many."""
        ...

    def active(self, plant: str, now: float) -> list[Window]:
        """The windows ending after ``now``, by vehicle, start, resource."""
        ...

    def vehicles(self, plant: str) -> dict[str, Window]:
        """Each vehicle's last window (latest end, then latest start): where it stands."""
        ...

    def close(self) -> None:
        """Release the store's connections or file."""
        ...


SQLITE_PREFIX = "sqlite:///"
POSTGRES_PREFIXES = ("postgresql://", "postgres://")


def open_store(url: str | None, path: Path | None) -> ReservationStore:
    """The store ``url`` names: None -> embedded, persisted at ``path`` (None: in memory only);
    ``sqlite:///FILE`` -> embedded, persisted in FILE; ``postgresql://...`` -> PostgreSQL (needs
    the ``reservations`` extra, psycopg 3). Any other URL is an ``InputError`` on ``reservations``."""
    if url is None or url == "":
        from corridor.service.reservations.embedded import EmbeddedStore

        return EmbeddedStore(path)
    if url.startswith(SQLITE_PREFIX):
        from corridor.service.reservations.embedded import EmbeddedStore

        file = url[len(SQLITE_PREFIX):]
        if not file:
            raise InputError("reservations", url, "sqlite:/// needs a file path (sqlite:///var/lib/corridor/r.db)")
        return EmbeddedStore(Path(file))
    if url.startswith(POSTGRES_PREFIXES):
        from corridor.service.reservations.postgres import PostgresStore

        return PostgresStore(url)
    raise InputError("reservations", url, "expected sqlite:///FILE or postgresql://USER@HOST:PORT/DB")
