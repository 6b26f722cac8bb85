"""Speed limits of a vehicle profile and the time profile of a path: piecewise constant speeds
along each part, the smallest of the gear's (or the corridor's) limit and the speed the lateral
acceleration limit allows on the local curvature (v = sqrt(a_lat / |kappa|)); speed changes are
taken as instantaneous (no longitudinal ramps), the vehicle stops at cusps. See docs/plant-file.md."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from .errors import InputError
from .geometry import wrap_angle

#: Speeds are rounded down to this step (m/s) so curvature-limited stretches merge into few pieces.
SPEED_STEP = 0.05


@dataclass(frozen=True)
class SpeedLimits:
    """m/s forward, reverse and on corridor segments; lateral acceleration in m/s^2."""

    forward: float = 1.0
    reverse: float = 0.3
    corridor: float = 1.5
    lateral_acceleration: float = 0.5

    def __post_init__(self) -> None:
        for name in ("forward", "reverse", "corridor", "lateral_acceleration"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise InputError(f"speed.{name}", value, "must be a positive number")


@dataclass(frozen=True)
class PartTiming:
    """Constant-speed pieces ``(length m, speed m/s)`` of one part and its duration (s)."""

    pieces: tuple[tuple[float, float], ...]
    duration: float


def part_timing(
    poses: np.ndarray, kind: str, limits: SpeedLimits, steps: tuple[np.ndarray, np.ndarray] | None = None
) -> PartTiming:
    """The time profile of a part's poses (the first one is the joint with the previous part;
    column 3 is the gear used to leave each pose); ``steps``: the poses' step lengths and
    |heading changes| when known (``corridor.core.path.path_steps`` of a path, sliced)."""
    if len(poses) < 2:
        return PartTiming((), 0.0)
    if steps is None:
        d = np.diff(poses[:, :2], axis=0)
        ds = np.hypot(d[:, 0], d[:, 1])
        turn = np.abs(wrap_angle(np.diff(poses[:, 2])))
    else:
        ds, turn = steps
    cap = limits.corridor if kind == "corridor" else limits.forward
    lengths, speeds = _speed_runs(np.ascontiguousarray(ds, dtype=np.float64),
                                  np.ascontiguousarray(turn, dtype=np.float64),
                                  np.ascontiguousarray(poses[:-1, 3], dtype=np.float64),
                                  float(limits.reverse), float(cap), float(limits.lateral_acceleration))
    pieces = list(zip(lengths.tolist(), speeds.tolist(), strict=True))
    duration = float(sum(length / v for length, v in pieces))
    return PartTiming(tuple((a, round(b, 6)) for a, b in pieces), duration)


@njit(cache=True, nogil=True)
def _speed_runs(
    ds: np.ndarray, turn: np.ndarray, gear: np.ndarray, reverse: float, forward: float, lateral: float
) -> tuple[np.ndarray, np.ndarray]:
    """Each step's speed (its gear's cap ``reverse`` / ``forward``, or less on the curvature
    ``turn / ds`` by the lateral acceleration, rounded down to ``SPEED_STEP``), consecutive steps
    of equal speed merged (``_merge_runs``)."""
    n = ds.shape[0]
    speed = np.empty(n)
    for i in range(n):
        kappa = turn[i] / max(ds[i], 1e-12)
        cap = reverse if gear[i] < 0 else forward
        v = min(cap, math.sqrt(lateral / max(kappa, 1e-12)))
        v = max(math.floor(v / SPEED_STEP + 1e-9) * SPEED_STEP, SPEED_STEP)
        speed[i] = cap if v >= cap - 1e-12 else v
    return _merge_runs(ds, speed)


@njit(cache=True, nogil=True)
def _merge_runs(lengths: np.ndarray, speeds: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Consecutive steps of equal speed merged: each run's length (summed in order, as a Python
    loop would) and speed."""
    n = lengths.shape[0]
    out_len = np.empty(n)
    out_speed = np.empty(n)
    k = -1
    for i in range(n):
        if k >= 0 and out_speed[k] == speeds[i]:
            out_len[k] += lengths[i]
        else:
            k += 1
            out_len[k] = lengths[i]
            out_speed[k] = speeds[i]
    return out_len[: k + 1], out_speed[: k + 1]
