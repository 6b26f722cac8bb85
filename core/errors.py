"""Errors raised by the planning core; each names the field and the offending value."""

from __future__ import annotations

from typing import Any

from corridor.schemas.geometry import finite_float

#: Why planning found no path (``NoPathError.reason``, ``PlanTimeoutError.reason``, the wire
#: ErrorInfo's ``reason``): the goal cannot be reached (proven by the 2D field or an exhausted
#: search), the expansion budget or the deadline ended a search, every path found touched an
#: obstacle between collision samples, or the assembled path failed validation.
UNREACHABLE, ITERATION_LIMIT, DEADLINE, SWEPT_COLLISION, VALIDATION = (
    "unreachable", "iteration_limit", "deadline", "swept_collision", "validation")
NO_PATH_REASONS = (UNREACHABLE, ITERATION_LIMIT, DEADLINE, SWEPT_COLLISION, VALIDATION)


class CorridorError(Exception):
    """Base error. ``code`` is the wire error code (a subclass sets its own with
    ``class X(Base, code="...")``), ``field`` the input that is wrong."""

    code = "bad_request"

    def __init_subclass__(cls, code: str | None = None, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if code is not None:
            cls.code = code

    def __init__(self, field: str, value: Any, message: str) -> None:
        self.field = field
        self.value = value
        self.message = message
        super().__init__(f"{field}={value!r}: {message}")


class InputError(CorridorError, ValueError):
    """A malformed or out-of-range input (NaN, non-positive radius, bad YAML, ...)."""


class MapLoadError(InputError):
    """A map YAML or image that cannot be read or is inconsistent."""


class OutOfMapError(InputError, code="out_of_map"):
    """A pose outside the grid map."""


class InCollisionError(InputError, code="in_collision"):
    """A pose where the vehicle footprint overlaps an obstacle."""


class UnknownStationError(InputError, code="unknown_station"):
    """A station id that the plant does not define."""


class UnknownVehicleError(InputError, code="unknown_vehicle"):
    """A vehicle profile name that the plant does not define."""


class NoPathError(CorridorError, code="no_path"):
    """No collision-free path (a leg's search was exhausted, or zones are not connected);
    ``reason`` is one of ``NO_PATH_REASONS`` (None: not known)."""

    def __init__(self, field: str, value: Any, message: str, reason: str | None = None) -> None:
        super().__init__(field, value, message)
        self.reason = reason


class PlanTimeoutError(CorridorError, code="timeout"):
    """A leg (or the request) ran out of time: ``reason`` is ``DEADLINE``."""

    reason = DEADLINE


class PlantError(InputError):
    """A plant file that fails validation; ``problems`` lists every finding."""

    def __init__(self, field: str, value: Any, message: str, problems: list[str] | None = None) -> None:
        super().__init__(field, value, message)
        self.problems = problems or [message]


def require_finite(field: str, value: float) -> float:
    """Return ``value`` as float, raising InputError if it is NaN, infinite or not a number
    (``corridor.schemas.geometry.finite_float``)."""
    return finite_float(field, value, InputError)


def require_positive(field: str, value: float) -> float:
    """Return ``value`` as float, raising InputError unless it is finite and > 0."""
    number = require_finite(field, value)
    if number <= 0.0:
        raise InputError(field, value, "must be > 0")
    return number
