"""Synthetic occupancy grids for tests and benchmarks: mazes of corridors and random clutter."""

from __future__ import annotations

import numpy as np

from corridor.core.grid_map import GridMap


def maze_grid(
    width_m: float = 64.0,
    height_m: float = 40.0,
    corridor_m: float = 2.5,
    wall_m: float = 0.5,
    resolution: float = 0.05,
    seed: int = 0,
    extra_openings: float = 0.15,
) -> GridMap:
    """A maze of ``corridor_m``-wide corridors between ``wall_m`` walls (a random spanning tree of
    cells, plus a fraction ``extra_openings`` of extra wall openings so several routes exist)."""
    rng = np.random.default_rng(seed)
    pitch = corridor_m + wall_m
    ncx = max(1, int((width_m - wall_m) // pitch))
    ncy = max(1, int((height_m - wall_m) // pitch))
    cells_per_m = 1.0 / resolution
    cols = int(round(width_m * cells_per_m))
    rows = int(round(height_m * cells_per_m))
    occ = np.ones((rows, cols), dtype=np.uint8)

    def span(i: int) -> tuple[int, int]:
        a = int(round((wall_m + i * pitch) * cells_per_m))
        return a, int(round((wall_m + i * pitch + corridor_m) * cells_per_m))

    for cx in range(ncx):
        for cy in range(ncy):
            x0, x1 = span(cx)
            y0, y1 = span(cy)
            occ[y0:y1, x0:x1] = 0
    visited = np.zeros((ncx, ncy), dtype=bool)
    stack = [(0, 0)]
    visited[0, 0] = True
    walls: list[tuple[int, int, int, int]] = []
    while stack:
        cx, cy = stack[-1]
        options = [(cx + dx, cy + dy) for dx, dy in ((1, 0), (-1, 0), (0, 1), (0, -1))
                   if 0 <= cx + dx < ncx and 0 <= cy + dy < ncy and not visited[cx + dx, cy + dy]]
        if not options:
            stack.pop()
            continue
        nxt = options[rng.integers(len(options))]
        visited[nxt] = True
        walls.append((cx, cy, *nxt))
        stack.append(nxt)
    for cx in range(ncx):
        for cy in range(ncy):
            for dx, dy in ((1, 0), (0, 1)):
                if cx + dx < ncx and cy + dy < ncy and rng.random() < extra_openings:
                    walls.append((cx, cy, cx + dx, cy + dy))
    for ax, ay, bx, by in walls:
        x0, x1 = span(min(ax, bx))
        y0, y1 = span(min(ay, by))
        if ax != bx:
            x1 = span(max(ax, bx))[1]
        else:
            y1 = span(max(ay, by))[1]
        occ[y0:y1, x0:x1] = 0
    return GridMap.from_array(occ, resolution)


def maze_cell_centre(i: int, j: int, corridor_m: float = 2.5, wall_m: float = 0.5) -> tuple[float, float]:
    """World (x, y) of the centre of maze cell (i, j) of :func:`maze_grid`."""
    pitch = corridor_m + wall_m
    return wall_m + i * pitch + corridor_m / 2.0, wall_m + j * pitch + corridor_m / 2.0


def clutter_grid(
    width_m: float, height_m: float, resolution: float, n_boxes: int, box_m: tuple[float, float], seed: int
) -> GridMap:
    """An open area with a wall border and ``n_boxes`` random axis-aligned boxes."""
    rng = np.random.default_rng(seed)
    rows = int(round(height_m / resolution))
    cols = int(round(width_m / resolution))
    occ = np.zeros((rows, cols), dtype=np.uint8)
    occ[0, :] = occ[-1, :] = 1
    occ[:, 0] = occ[:, -1] = 1
    for _ in range(n_boxes):
        w = rng.uniform(*box_m) / resolution
        h = rng.uniform(*box_m) / resolution
        c = rng.uniform(0, cols - w)
        r = rng.uniform(0, rows - h)
        occ[int(r):int(r + h) + 1, int(c):int(c + w) + 1] = 1
    return GridMap.from_array(occ, resolution)
