"""What each part of a path is, exactly: fixed Bezier segments of the plant, or a start pose and
a sequence of constant-curvature motions (Hybrid A* primitives, then the Reeds-Shepp shot).

A Hybrid A* search reports what it drove (``search_motions``: its primitives, then the
Reeds-Shepp shot's word). From sampled poses alone, ``motions_from_poses`` recovers the primitive
sequence exactly: every step between two sampled poses lies on one line or circle, so
its signed curvature and length follow from the chord and the heading change, and the steps of
one primitive (or one Reeds-Shepp segment) are equal pieces of it. Sampling the recovered motions
as the search does (``corridor.schemas.path_sampling``) gives the same poses back.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .geometry import wrap_angle

Pose = tuple[float, float, float]


@dataclass(frozen=True)
class Motion:
    """A line (``curvature`` 0) or circular arc driven ``length`` metres (> 0) with ``gear`` +1
    (forward) or -1 (reverse); ``curvature`` is signed (1/m, > 0 turns the heading left)."""

    curvature: float
    length: float
    gear: int


@dataclass(frozen=True)
class BezierPiece:
    """One fixed plant segment: its id, the nodes it joins, control points, driving gear and
    arc length (m)."""

    segment: str
    from_node: int
    to_node: int
    control_points: tuple[tuple[float, float], ...]
    gear: int
    length: float = 0.0


@dataclass(frozen=True)
class PartGeometry:
    """The exact geometry of a part: ``beziers`` for a fixed part; otherwise ``start`` and the
    ``motions`` from it, of which those from index ``analytic_from`` on are the analytic
    (Reeds-Shepp) shot (None: the leg ended without one)."""

    start: Pose
    motions: tuple[Motion, ...] = ()
    analytic_from: int | None = None
    beziers: tuple[BezierPiece, ...] = ()

    @property
    def length(self) -> float:
        """Driven length in metres."""
        return float(sum(m.length for m in self.motions) + sum(b.length for b in self.beziers))


def _step_motions(poses: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per step between consecutive poses: signed curvature (snapped to 0 or +-1/radius when
    within 1e-6 relative), length (> 0) and gear (+-1)."""
    d = np.diff(poses[:, :2], axis=0)
    chord = np.hypot(d[:, 0], d[:, 1])
    dth = wrap_angle(np.diff(poses[:, 2]))
    along = d[:, 0] * np.cos(poses[:-1, 2]) + d[:, 1] * np.sin(poses[:-1, 2])
    gear = np.where(along < 0.0, -1, 1)
    turning = np.abs(dth) > 1e-9
    with np.errstate(divide="ignore", invalid="ignore"):
        kappa = np.where(turning, 2.0 * np.sin(0.5 * dth) / (gear * np.maximum(chord, 1e-300)), 0.0)
    limit = 1.0 / radius
    snap = turning & (np.abs(np.abs(kappa) - limit) <= 1e-6 * limit)
    kappa = np.where(snap, np.sign(kappa) * limit, kappa)
    with np.errstate(divide="ignore", invalid="ignore"):
        length = np.where(turning, np.abs(dth / kappa), chord)
    return kappa, length, gear


def _pieces(length: float, spacing: float) -> int:
    return max(1, math.ceil(length / spacing - 1e-9))


def motions_from_poses(
    poses: np.ndarray, radius: float, prim_len: float, prim_arc: float, spacing: float
) -> tuple[tuple[Motion, ...], int | None]:
    """The primitive sequence of a Hybrid A* leg sampled at ``spacing`` (its straight primitive is
    ``prim_len`` long, its arcs ``prim_arc`` at ``radius``): one Motion per search primitive, then
    one per segment of the analytic shot (whose first index is returned, None without one)."""
    poses = np.asarray(poses, dtype=np.float64)
    if len(poses) < 2:
        return (), None
    kappa_a, length_a, gear_a = _step_motions(poses, radius)
    kappa, length, gear = kappa_a.tolist(), length_a.tolist(), gear_a.tolist()  # scalar loop below
    n = len(kappa)
    counts = (_pieces(prim_len, spacing), _pieces(prim_arc, spacing))
    full = (prim_len, prim_arc)
    limit = 1.0 / radius
    motions: list[Motion] = []
    analytic_from: int | None = None
    i = 0
    while i < n:
        k, g = kappa[i], gear[i]
        turn = 0 if k == 0.0 else 1
        m = counts[turn]
        if analytic_from is None and (k == 0.0 or abs(abs(k) - limit) == 0.0) and i + m <= n:
            piece = full[turn] / m
            end = i + m
            if (
                all(kappa[t] == k for t in range(i, end))
                and all(gear[t] == g for t in range(i, end))
                and all(abs(length[t] - piece) <= 1e-6 for t in range(i, end))
            ):
                motions.append(Motion(float(k), float(full[turn]), int(g)))
                i = end
                continue
        if analytic_from is None:
            analytic_from = len(motions)
        j = i + 1
        while j < n and kappa[j] == k and gear[j] == g:
            j += 1
        motions.append(Motion(float(k), float(length_a[i:j].sum()), int(g)))
        i = j
    return tuple(motions), analytic_from


@functools.lru_cache(maxsize=64)
def _primitive_motions(radius: float, prim_len: float, prim_arc: float) -> tuple[Motion, ...]:
    """The Motion of each of the six primitives (index ``p``: turn ``p % 3 - 1``, forward when
    ``p < 3``), made once per primitive set and shared (a Motion is immutable)."""
    inverse = 1.0 / radius
    curvature = (-inverse, 0.0, inverse)  # by turn + 1
    return tuple(Motion(curvature[p % 3], prim_len if p % 3 == 1 else prim_arc, 1 if p < 3 else -1) for p in range(6))


def search_motions(
    prims: Sequence[int], shot_types: Sequence[int], shot_lengths: Sequence[float], radius: float, prim_len: float,
    prim_arc: float,
) -> tuple[tuple[Motion, ...], int | None]:
    """The motions of a Hybrid A* leg from what the search drove, without its sampled poses: one
    Motion per primitive index in ``prims`` (start to goal; ``p % 3 - 1`` the turn, ``p < 3``
    forward), then the analytic shot's Reeds-Shepp segments (types 0 straight, 1 left, 2 right;
    signed lengths in metres, zero-length ones skipped, consecutive ones of one curvature and gear
    joined, as :func:`motions_from_poses` recovers them); its first index, None without a shot."""
    by_primitive = _primitive_motions(radius, prim_len, prim_arc)
    motions = [by_primitive[p] for p in prims]
    if not len(shot_lengths):
        return tuple(motions), None
    analytic_from = len(motions)
    inverse = 1.0 / radius
    seg_curvature = (0.0, inverse, -inverse)  # by segment type
    for seg, length in zip(shot_types, shot_lengths, strict=True):
        if length == 0.0:
            continue
        kappa, gear = seg_curvature[int(seg)], 1 if length > 0.0 else -1
        if len(motions) > analytic_from and motions[-1].curvature == kappa and motions[-1].gear == gear:
            motions[-1] = Motion(kappa, motions[-1].length + abs(length), gear)
        else:
            motions.append(Motion(kappa, abs(float(length)), gear))
    return tuple(motions), (analytic_from if len(motions) > analytic_from else None)


def leg_geometry(poses: np.ndarray, radius: float, prim_len: float, prim_arc: float, spacing: float) -> PartGeometry:
    """The PartGeometry of a Hybrid A* leg's poses (see ``motions_from_poses``)."""
    motions, analytic_from = motions_from_poses(poses, radius, prim_len, prim_arc, spacing)
    p = poses[0]
    return PartGeometry((float(p[0]), float(p[1]), float(p[2])), motions, analytic_from)


def fixed_geometry(segments: Sequence, start: Pose) -> PartGeometry:
    """The PartGeometry of fixed plant segments (``corridor.core.plant.Segment``) in driving order."""
    pieces = tuple(
        BezierPiece(
            str(s.id),
            int(s.from_node),
            int(s.to_node),
            tuple((float(x), float(y)) for x, y in s.curve.control_points),
            int(s.direction),
            float(s.curve.length),
        )
        for s in segments
    )
    return PartGeometry((float(start[0]), float(start[1]), float(start[2])), beziers=pieces)
