"""Reservation stores: the windows granted to vehicles on resources (issue 25), embedded (in process,
persisted in SQLite) or shared by several instances in PostgreSQL (an exclusion constraint)."""

from corridor.service.reservations.conflict import UNCHECKED, GrantConflict, StaleGrant
from corridor.service.reservations.store import ReservationStore, open_store

__all__ = ["UNCHECKED", "GrantConflict", "ReservationStore", "StaleGrant", "open_store"]
