"""Which zone-route alternatives of a reserved plan need no schedule (docs/traffic.md, *Service*):
one that cannot arrive before the best schedule found so far even without a wait, and one whose
body crosses a cell another vehicle has stood on since before the departure with no plan to
leave (its schedule would be ``Blocked``). Both tests are exact: nothing is skipped that could
have been granted earlier."""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from corridor.core.traffic.cells import KEY_OFFSET, KEY_SPAN, CellGrid, convex_hull
from corridor.core.traffic.schedule import footprint_polygon
from corridor.core.traffic.windows import Blocked, Window

#: resources, after -> windows on them ending after ``after`` (the store's, other vehicles').
Lookup = Callable[[Iterable[str], float], dict[str, list[Window]]]


def free_running_s(parts: Sequence[tuple]) -> float:
    """The plan's duration without a wait: the sum of its parts' durations (s)."""
    return float(sum(p[3].duration if hasattr(p[3], "duration") else float(p[3]) for p in parts))


def body_points(footprint, margin_m: float) -> np.ndarray:
    """Vehicle-frame points the cell model always counts as covered: the hull's corners (the cells
    touching the hull inflated by ``margin_m`` > 0 hold them) and the reference point when it lies
    inside the hull."""
    hull = convex_hull(footprint_polygon(footprint))
    points = [hull] if margin_m > 0 else []
    edges = np.roll(hull, -1, axis=0) - hull
    if len(hull) >= 3 and np.all(edges[:, 0] * -hull[:, 1] - edges[:, 1] * -hull[:, 0] > 0):
        points.append(np.zeros((1, 2)))  # counter-clockwise hull, origin strictly left of every edge
    return np.vstack(points) if points else np.zeros((0, 2))


def covered_keys(grid: CellGrid, poses: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(poses, points) cell keys of the cells holding ``points`` (vehicle frame) at each pose:
    cells the path's windows certainly include (docs/traffic.md, *Cells*: a cell holding a point
    the footprint covers at some time is in the window at that time)."""
    c, s = np.cos(poses[:, 2])[:, None], np.sin(poses[:, 2])[:, None]
    x = poses[:, 0:1] + c * points[None, :, 0] - s * points[None, :, 1]
    y = poses[:, 1:2] + s * points[None, :, 0] + c * points[None, :, 1]
    i = np.floor((x - grid.origin_x) / grid.size).astype(np.int64)
    j = np.floor((y - grid.origin_y) / grid.size).astype(np.int64)
    return (i + KEY_OFFSET) * KEY_SPAN + (j + KEY_OFFSET)


def covered_cells(grid: CellGrid, poses: np.ndarray, points: np.ndarray) -> list[str]:
    """The names of the cells ``covered_keys`` gives, once each."""
    known, name = grid.names_known(), grid.name
    return [known.get(k) or name(k) for k in np.unique(covered_keys(grid, poses, points)).tolist()]


def sparse(poses: np.ndarray, spacing: float) -> np.ndarray:
    """Every k-th pose (and the last), k such that the mean step is about ``spacing`` m: fewer
    cells to look up; any subset of the poses still only finds cells the path certainly holds."""
    if len(poses) < 3:
        return poses
    step = float(np.hypot(*np.diff(poses[:, :2], axis=0).T).mean())
    stride = max(1, int(spacing / step)) if step > 0 else 1
    return poses[np.r_[np.arange(0, len(poses) - 1, stride), len(poses) - 1]]


@dataclass(frozen=True)
class BodyCells:
    """The cells a path's body certainly covers: per (sparse pose, point) its cell key (row-major:
    by pose, then point), the distinct keys sorted, their names, and those names as a set."""

    keys: np.ndarray
    cells: np.ndarray
    names: list[str]
    name_set: frozenset[str]


def body_cells(grid: CellGrid, poses: np.ndarray, points: np.ndarray) -> BodyCells:
    """``BodyCells`` of the path ``poses`` (every pose about a quarter cell apart) for ``points``."""
    keys = covered_keys(grid, sparse(poses, 0.5 * grid.size), points).ravel()
    cells = np.unique(keys)
    known, name = grid.names_known(), grid.name
    names = [known.get(k) or name(k) for k in cells.tolist()]
    return BodyCells(keys, cells, names, frozenset(names))


def first_stand(body: BodyCells, held: Mapping[str, Window], since: float) -> Window | None:
    """Of ``held`` (open-ended windows of other vehicles by resource, any subset of resources),
    the stand from ``since`` or earlier on a cell of ``body``, the first along the path."""
    standing = {c: w for c, w in held.items() if c in body.name_set and math.isinf(w.end) and w.start <= since}
    if not standing:
        return None
    hit = np.array([n in standing for n in body.names])
    first = np.flatnonzero(hit[np.searchsorted(body.cells, body.keys)])[0]
    return standing[body.names[int(np.searchsorted(body.cells, body.keys[first]))]]


def stand_in_the_way(grid: CellGrid, poses: np.ndarray, points: np.ndarray, lookup: Lookup, since: float,
                     open_ended_after: float) -> Window | None:
    """The open-ended window, from ``since`` (the departure plus the time margin) or earlier, of
    another vehicle on a cell the path's body covers, the first along the path (None: no such
    stand). No departure passes before such a stand began, so the path's schedule is ``Blocked``
    whatever else it meets."""
    if len(points) == 0:
        return None
    body = body_cells(grid, poses, points)
    held = lookup(body.names, open_ended_after)
    return first_stand(body, {c: w for c, ws in held.items() for w in ws if math.isinf(w.end)}, since)


def stand_blocked(vehicle: str, stand: Window) -> Blocked:
    """The ``Blocked`` of a path that meets ``stand`` (as the scheduler words it)."""
    return Blocked(stand.vehicle, stand.resource, f"vehicle {stand.vehicle!r} stands on {stand.resource} with no "
                   f"plan to leave, in the way of vehicle {vehicle!r}")
