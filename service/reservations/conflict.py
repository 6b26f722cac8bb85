"""The refusal of a grant or shift that overlaps another vehicle's window (both stores raise it)."""

from __future__ import annotations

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
