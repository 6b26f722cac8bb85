"""Free-running times of a path's poses (no waits): each part's steps timed by its speed pieces
(``corridor.core.timing.PartTiming``) or, given only a duration, by arc length; and the wait points."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..path import step_lengths
from ..timing import PartTiming

#: Part kinds whose both end poses are wait points (a corridor part: only its first pose).
BOTH_ENDS_WAIT = ("entry", "exit", "hybrid_astar")


def part_steps(start: int, end: int) -> tuple[int, int]:
    """The steps (j: pose j -> j + 1) a part ``[start, end)`` times: from the joint with the previous
    part (pose ``start - 1``) to its last pose, as ``corridor.service.replies.wire_part`` times it."""
    return max(start - 1, 0), max(end - 1, 0)


def time_path(
    poses: np.ndarray,
    part_bounds: Sequence[tuple[str, int, int]],
    part_durations: Sequence[float | PartTiming],
    depart_at: float,
) -> np.ndarray:
    """One time per pose (s since the epoch, the first ``depart_at``), no waits. A part given as a
    ``PartTiming`` is timed along its arc length by its constant-speed pieces, one given as a
    duration (s) at the constant speed that takes it; either way it lasts exactly its duration."""
    poses = np.asarray(poses, dtype=np.float64)
    n = len(poses)
    if len(part_bounds) != len(part_durations):
        raise ValueError(f"part_durations: {len(part_durations)} values for {len(part_bounds)} parts")
    ds = step_lengths(poses) if n > 1 else np.zeros(0)
    dt = np.zeros(max(n - 1, 0))
    for (_kind, start, end), timing in zip(part_bounds, part_durations, strict=True):
        a, b = part_steps(int(start), int(end))
        if b <= a:
            continue
        steps = ds[a:b]
        s = np.concatenate(([0.0], np.cumsum(steps)))
        if isinstance(timing, PartTiming):
            duration = float(timing.duration)
            lengths = np.array([0.0] + [p[0] for p in timing.pieces])
            times = np.array([0.0] + [p[0] / p[1] for p in timing.pieces])
            at = np.interp(s * (np.cumsum(lengths)[-1] / max(s[-1], 1e-12)), np.cumsum(lengths), np.cumsum(times))
        else:
            duration = float(timing)
            at = s / max(s[-1], 1e-12) * duration
        if at[-1] > 0:
            at *= duration / at[-1]
        dt[a:b] = np.diff(at)
    return depart_at + np.concatenate(([0.0], np.cumsum(dt)))


def wait_points(part_bounds: Sequence[tuple[str, int, int]], n: int) -> list[int]:
    """Pose indices where a vehicle may wait (docs/traffic.md): the start and goal poses, a corridor
    part's first pose, both ends of an entry, exit or hybrid_astar part."""
    found = {0, n - 1}
    for kind, start, end in part_bounds:
        first, last = part_steps(int(start), int(end))
        found.add(first)
        if kind in BOTH_ENDS_WAIT:
            found.add(last)
    return sorted(k for k in found if 0 <= k < n)


def path_parts(path, speeds) -> list[tuple[str, int, int, PartTiming]]:
    """``schedule``'s parts of a ``corridor.core.path.Path``: (kind, start, end, PartTiming) with the
    time profile the reply reports (``speeds``: the profile's ``SpeedLimits``)."""
    from ..path import path_steps
    from ..timing import part_timing

    poses = path.poses
    ds, turn = path_steps(poses)
    out = []
    for part in path.parts:
        a, b = part_steps(int(part.start), int(part.end))
        timing = part_timing(poses[a: b + 1], part.kind, speeds, (ds[a:b], turn[a:b]))
        out.append((part.kind, int(part.start), int(part.end), timing))
    return out
