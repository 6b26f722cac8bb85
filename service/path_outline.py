"""A cached path's outline: what the fleet state's invalidation reads of a cached plan or leg
(its box, and the poses near a box) without going through every pose (``cache``, ``fleet_state``)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


class _Outlined:
    """What the fleet state's invalidation reads of a cached path: its box and the poses near a
    box, found through its outline (made once, on the planning thread)."""

    _outline: PathOutline | None = None

    def poses(self, lo: int = 0, hi: int | None = None) -> np.ndarray:
        """The poses ``[lo, hi)`` as an (N, 3) array (x, y, theta)."""
        raise NotImplementedError

    def outline(self) -> PathOutline:
        """Every ``OUTLINE_STRIDE``-th pose of the path (made once)."""
        if self._outline is None:
            self._outline = PathOutline.of(self.poses())
        return self._outline

    def box(self) -> tuple[float, float, float, float] | None:
        """(min x, min y, max x, max y) of the poses (None without poses)."""
        return self.outline().box

    def near(self, box: tuple[float, float, float, float], reach: float) -> np.ndarray:
        """The poses of the stretch of the path that comes within ``reach`` of ``box`` (a few
        more either side)."""
        span = self.outline().span(box, reach)
        return np.zeros((0, 3)) if span is None else self.poses(*span)


#: Poses between two points of a path's outline.
OUTLINE_STRIDE = 16


@dataclass(frozen=True)
class PathOutline:
    """Every ``OUTLINE_STRIDE``-th pose of a path (and its last), the longest stretch of path
    between two of them, and the path's bounding box: enough to find, without the whole path,
    the stretch that can come near a box (a fleet state's new items)."""

    index: np.ndarray  # (M,) pose indices
    xy: np.ndarray  # (M, 2) float32
    gap: float  # the longest path length between consecutive outline points (m)
    box: tuple[float, float, float, float] | None

    @classmethod
    def of(cls, poses: np.ndarray) -> PathOutline:
        n = len(poses)
        if n == 0:
            return cls(np.zeros(0, dtype=np.int32), np.zeros((0, 2), dtype=np.float32), 0.0, None)
        index = np.unique(np.append(np.arange(0, n, OUTLINE_STRIDE), n - 1)).astype(np.int32)
        steps = np.hypot(np.diff(poses[:, 0]), np.diff(poses[:, 1]))
        along = np.concatenate(([0.0], np.cumsum(steps)))[index]
        gap = float(np.diff(along).max()) if len(index) > 1 else 0.0
        return cls(index, poses[index, :2].astype(np.float32), gap + 1e-3, _poses_box(poses))

    def span(self, box: tuple[float, float, float, float], reach: float) -> tuple[int, int] | None:
        """``[lo, hi)`` pose indices that hold every pose within ``reach`` of ``box`` (one outline
        point more either side), or None when no pose comes that near."""
        if self.box is None:
            return None
        x0, y0, x1, y1 = box
        if self.box[0] - reach > x1 or self.box[2] + reach < x0 or self.box[1] - reach > y1 or self.box[3] + reach < y0:
            return None
        margin = reach + self.gap
        xy = self.xy
        inside = (xy[:, 0] >= x0 - margin) & (xy[:, 0] <= x1 + margin) & (xy[:, 1] >= y0 - margin) & (
            xy[:, 1] <= y1 + margin
        )
        hits = np.flatnonzero(inside)
        if len(hits) == 0:
            return None
        lo = int(self.index[max(0, hits[0] - 1)])
        hi = int(self.index[min(len(self.index) - 1, hits[-1] + 1)]) + 1
        return lo, hi


def _poses_box(poses: np.ndarray) -> tuple[float, float, float, float] | None:
    if len(poses) == 0:
        return None
    lo, hi = poses[:, :2].min(axis=0), poses[:, :2].max(axis=0)
    return float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])
