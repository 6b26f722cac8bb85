"""Reservation stores: the windows granted to vehicles on resources (issue 25), embedded (in process,
persisted in SQLite) or shared by several instances in PostgreSQL (an exclusion constraint)."""

from corridor.service.reservations.conflict import UNCHECKED, AlreadyGranted, GrantConflict, StaleGrant
from corridor.service.reservations.receipts import Receipt, path_digest, request_digest
from corridor.service.reservations.store import ReservationStore, open_store

__all__ = ["UNCHECKED", "AlreadyGranted", "GrantConflict", "Receipt", "ReservationStore", "StaleGrant", "open_store",
           "path_digest", "request_digest"]
