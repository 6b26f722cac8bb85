"""Reservation windows: one vehicle's claim on one resource (a grid cell) over a time interval."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Window:
    """A vehicle occupies `resource` over [start, end] (s since the Unix epoch; end math.inf = open-ended stand)."""

    vehicle: str
    resource: str
    start: float
    end: float
    plan_id: str = ""


class Blocked(Exception):  # noqa: N818 (the name is fixed by the traffic contract)
    """No schedule fits: `vehicle` holds `resource` (or the horizon ran out); `reason` says which."""

    def __init__(self, vehicle: str, resource: str, reason: str) -> None:
        super().__init__(f"blocked by vehicle {vehicle!r} on {resource}: {reason}")
        self.vehicle = vehicle
        self.resource = resource
        self.reason = reason
