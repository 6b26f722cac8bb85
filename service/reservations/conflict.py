"""The refusal of a grant or shift that overlaps another vehicle's window (both stores raise it)."""

from __future__ import annotations

from typing import Any

from corridor.core.traffic.windows import Window


class GrantConflict(Exception):  # noqa: N818 (the name is fixed by the design, docs/fleet.md)
    """A grant (or shift) refused: ``vehicle`` holds ``resource`` over ``window``, which overlaps
    ``requested`` (the refused window, when known). Nothing was changed."""

    def __init__(self, vehicle: str, resource: str, window: Window, requested: Window | None = None) -> None:
        self.vehicle = vehicle
        self.resource = resource
        self.window = window
        self.requested = requested
        asked = f" (asked [{requested.start}, {requested.end}) for {requested.vehicle!r})" if requested else ""
        super().__init__(f"vehicle {vehicle!r} holds {resource} over [{window.start}, {window.end}){asked}")


class StaleGrant(Exception):  # noqa: N818 - a refusal, like GrantConflict
    """A grant refused because ``vehicle`` no longer stands where the grant was scheduled from:
    its open-ended windows belong to plan ``found`` (None: it stands nowhere), not ``expected``
    (another grant for it went in first: a re-sent request, or two requests for one vehicle).
    Nothing was changed."""

    def __init__(self, vehicle: str, expected: str | None, found: str | None) -> None:
        self.vehicle, self.expected, self.found = vehicle, expected, found
        super().__init__(f"vehicle {vehicle!r} stands by plan {found!r}, not {expected!r}")


class Unchecked:
    """The ``standing`` default of a grant: where the vehicle stands is not checked."""

    def __repr__(self) -> str:
        return "UNCHECKED"


UNCHECKED = Unchecked()


class AlreadyGranted(StaleGrant):
    """A grant refused because the vehicle stands by the plan this very request was granted
    before (``receipt``: a re-sent request whose first reply was lost). Nothing was changed."""

    def __init__(self, vehicle: str, expected: str | None, receipt: Any) -> None:
        super().__init__(vehicle, expected, receipt.plan_id)
        self.receipt = receipt
