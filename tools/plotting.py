"""Plots like the paper's figures (optional extra ``plot``: matplotlib, imported lazily).

Grid in grey, machine areas green, corridors pink, forward Bezier segments red, reverse blue,
node numbers, stations, and a planned path coloured by part with a legend.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path as FsPath
from typing import Any

import numpy as np

from corridor.core.errors import InputError
from corridor.core.geometry import polygon_area

PART_STYLE = {
    "exit": ("#ff8c00", "exit path"),
    "corridor": ("#8b008b", "corridor path"),
    "hybrid_astar": ("#111111", "Hybrid A*"),
    "entry": ("#00a0e0", "entry path"),
}


def _pyplot():
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise InputError("plot", "matplotlib", "plotting needs matplotlib: pip install 'corridor[plot]'") from None
    return plt


def _ring_path(rings: list[np.ndarray]):
    from matplotlib.path import Path as MplPath

    verts, codes = [], []
    for k, ring in enumerate(rings):
        r = np.asarray(ring, dtype=float)
        area = polygon_area(r)
        if (k == 0) != (area > 0):  # outer counter-clockwise, holes clockwise
            r = r[::-1]
        verts += r.tolist() + [r[0].tolist()]
        codes += [MplPath.MOVETO] + [MplPath.LINETO] * (len(r) - 1) + [MplPath.CLOSEPOLY]
    return MplPath(verts, codes)


def plot_plant(
    plant: Any,
    out: str | FsPath,
    result: Any = None,
    *,
    title: str = "",
    dpi: int = 110,
    warnings: Sequence[tuple[Sequence[float], str]] = (),
) -> FsPath:
    """Draw ``plant`` (and the RouteResult ``result`` if given) into a PNG at ``out``; each of
    ``warnings`` = (``[x0, y0, x1, y1]``, label) is drawn as an orange box with its label."""
    plt = _pyplot()
    from matplotlib import transforms
    from matplotlib.lines import Line2D
    from matplotlib.patches import PathPatch, Rectangle

    grid = plant.grid
    fig, ax = plt.subplots(figsize=(16, 10.5))
    extent = (
        grid.origin_x,
        grid.origin_x + grid.cols * grid.resolution,
        grid.origin_y,
        grid.origin_y + grid.rows * grid.resolution,
    )
    img = ax.imshow(
        np.where(grid.occupied != 0, 0.25, 1.0),
        cmap="gray",
        vmin=0,
        vmax=1,
        origin="lower",
        extent=extent,
        interpolation="nearest",
        zorder=0,
    )
    if grid.origin_yaw:
        img.set_transform(
            transforms.Affine2D().rotate_around(grid.origin_x, grid.origin_y, grid.origin_yaw) + ax.transData
        )
    handles = []
    for zone in plant.zones.values():
        colour = "#2ca02c" if zone.kind == "machine_area" else "#ff69b4"
        ax.add_patch(
            PathPatch(
                _ring_path(list(zone.rings)),
                facecolor=colour,
                alpha=0.22 if zone.kind == "machine_area" else 0.45,
                edgecolor=colour,
                lw=0.8,
                zorder=1,
            )
        )
        c = zone.centroid
        ax.text(
            c[0],
            c[1],
            zone.id,
            fontsize=9,
            color="#225522" if zone.kind == "machine_area" else "#aa2266",
            ha="center",
            va="center",
            alpha=0.8,
            zorder=2,
        )
    if plant.zones:
        handles += [
            PathPatch(
                _ring_path([np.array([[0, 0], [1, 0], [1, 1]])]), facecolor="#2ca02c", alpha=0.3, label="machine area"
            ),
            PathPatch(
                _ring_path([np.array([[0, 0], [1, 0], [1, 1]])]), facecolor="#ff69b4", alpha=0.5, label="corridor"
            ),
        ]
    for seg in plant.segments.values():
        colour = "#d62728" if seg.direction > 0 else "#1f3fdf"
        ax.plot(seg.poses[:, 0], seg.poses[:, 1], color=colour, lw=1.0, zorder=3, alpha=0.9)
        mid = seg.poses[len(seg.poses) // 2]
        dx, dy = np.cos(mid[2]) * mid[3], np.sin(mid[2]) * mid[3]
        ax.annotate(
            "",
            xy=(mid[0] + 0.35 * dx, mid[1] + 0.35 * dy),
            xytext=(mid[0], mid[1]),
            arrowprops={"arrowstyle": "->", "color": colour, "lw": 0.9},
            zorder=3,
        )
    if plant.segments:
        handles += [
            Line2D([], [], color="#d62728", lw=1.2, label="forward segment"),
            Line2D([], [], color="#1f3fdf", lw=1.2, label="reverse segment"),
        ]
    for nid, (x, y) in plant.nodes.items():
        ax.plot(x, y, "o", ms=2.2, color="#333333", zorder=4)
        ax.text(x + 0.15, y + 0.15, str(nid), fontsize=5.5, color="#333333", zorder=4)
    for st in plant.stations.values():
        x, y, th = st.pose
        ax.plot(x, y, "s", ms=5, mfc="none", mec="#000000", zorder=5)
        ax.text(
            x, y - 1.0 if np.sin(th) > 0 else y + 0.6, f"S{st.id}", fontsize=8, weight="bold", ha="center", zorder=5
        )
    for (x0, y0, x1, y1), label in warnings:
        ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, facecolor="none", edgecolor="#ff7f0e", lw=1.6,
                               hatch="///", zorder=5))
        ax.text(x1 + 0.2, 0.5 * (y0 + y1), label, fontsize=7, color="#b35900", va="center", zorder=5)
    if warnings:
        handles.append(PathPatch(_ring_path([np.array([[0, 0], [1, 0], [1, 1]])]), facecolor="none",
                                 edgecolor="#ff7f0e", hatch="///", label="warning (see the notes)"))
    if result is not None and getattr(result, "path", None) is not None:
        poses = result.path.poses
        seen = set()
        for part in result.path.parts:
            colour, name = PART_STYLE.get(part.kind, ("#000000", part.kind))
            lo, hi = part.start, min(part.end + 1, len(poses))
            seg = poses[lo:hi]
            rev = seg[:, 3] < 0
            ax.plot(
                seg[:, 0],
                seg[:, 1],
                color=colour,
                lw=2.6,
                alpha=0.85,
                zorder=6,
                ls="-" if not rev.all() else (0, (3, 1.5)),
            )
            if part.kind not in seen:
                handles.append(Line2D([], [], color=colour, lw=2.6, label=name))
                seen.add(part.kind)
        for wp in getattr(result, "waypoints", []) or []:
            ax.plot(wp[0], wp[1], "*", ms=11, color="#ffd700", mec="#000000", zorder=7)
            ax.annotate(
                "",
                xy=(wp[0] + 0.9 * np.cos(wp[2]), wp[1] + 0.9 * np.sin(wp[2])),
                xytext=(wp[0], wp[1]),
                arrowprops={"arrowstyle": "->", "color": "#000000", "lw": 1.0},
                zorder=7,
            )
        if getattr(result, "waypoints", None):
            handles.append(Line2D([], [], marker="*", ls="", ms=11, color="#ffd700", mec="#000000", label="waypoint"))
        start, end = poses[0], poses[-1]
        ax.plot(start[0], start[1], "o", ms=8, color="#00cc00", mec="k", zorder=8)
        ax.plot(end[0], end[1], "X", ms=9, color="#ff0000", mec="k", zorder=8)
    ax.set_xlim(extent[0], extent[1])
    ax.set_ylim(extent[2], extent[3])
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    if title:
        ax.set_title(title)
    if handles:
        ax.legend(
            handles=handles,
            loc="upper center",
            bbox_to_anchor=(0.5, -0.06),
            ncol=min(len(handles), 8),
            fontsize=9,
            frameon=False,
        )
    fig.tight_layout()
    out = FsPath(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=dpi)
    plt.close(fig)
    return out
