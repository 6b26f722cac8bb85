"""Merging machine-area rectangles into fewer, larger polygon zones.

The rectangle cover cuts open floor with scattered obstacles (SLAM walls, diagonal racks) into
hundreds of strips. Adjacent machine-area rectangles are merged, longest contact first, while the
union stays one simple orthogonal ring (no hole, no two cells touching only at a corner) of at most
``max_vertices`` corners. A rectangle that touches a corridor or junction stays as drawn: the
loader derives one opening per pair of zones (the longest shared edge), which must stay the one the
lanes use, and the route's corridor mouths (``Plant.route``) stay the zones they were drafted as.

Cells of the detection grid as elsewhere in the drafter (row 0 = lowest y); a ring is a list of
corners ``(col, row)``, counter-clockwise."""

from __future__ import annotations

import numpy as np

from .layout import AREA, Contact, ZoneBox


def _mask(parts: list[tuple[int, int, int, int]]) -> tuple[np.ndarray, int, int]:
    """The union of ``parts`` (r0, r1, c0, c1) as a boolean mask with a one-cell empty border;
    returns the mask and the (row, col) of its cell 0, 0."""
    r0 = min(p[0] for p in parts) - 1
    c0 = min(p[2] for p in parts) - 1
    r1 = max(p[1] for p in parts) + 1
    c1 = max(p[3] for p in parts) + 1
    m = np.zeros((r1 - r0, c1 - c0), dtype=bool)
    for a, b, c, d in parts:
        m[a - r0 : b - r0, c - c0 : d - c0] = True
    return m, r0, c0


def simple_union(parts: list[tuple[int, int, int, int]], max_vertices: int) -> bool:
    """Whether the union of the rectangles ``parts`` is one simple ring of at most ``max_vertices``
    corners, from its 2 x 2 cell windows: a window with two diagonal cells is a corner the ring would
    touch itself at; windows with one or three cells are the corners; with no diagonal windows
    the Euler number (pieces less holes) is (n1 - n3) / 4, which must be 1."""
    m, _, _ = _mask(parts)
    a, b, c, d = m[:-1, :-1], m[:-1, 1:], m[1:, :-1], m[1:, 1:]
    if np.any((a & d & ~b & ~c) | (b & c & ~a & ~d)):
        return False
    count = a.astype(np.int8) + b + c + d
    n1, n3 = int(np.count_nonzero(count == 1)), int(np.count_nonzero(count == 3))
    return n1 + n3 <= max_vertices and n1 - n3 == 4


def outline(parts: list[tuple[int, int, int, int]], max_vertices: int) -> list[tuple[int, int]] | None:
    """The counter-clockwise ring of corners ``(col, row)`` around the union of the rectangles
    ``parts``, or None when the union is not one simple ring of at most ``max_vertices`` corners."""
    m, r0, c0 = _mask(parts)
    # two cells touching only at a corner would make the ring touch itself
    a, b, c, d = m[:-1, :-1], m[:-1, 1:], m[1:, :-1], m[1:, 1:]
    if np.any((a & d & ~b & ~c) | (b & c & ~a & ~d)):
        return None
    nxt: dict[tuple[int, int], tuple[int, int]] = {}
    # horizontal cell edges on the line y = r between rows r - 1 and r (interior on the left)
    below, above = m[:-1, :], m[1:, :]
    for r, c in zip(*np.nonzero(below & ~above), strict=True):  # interior below: walk west
        nxt[(int(c) + 1, int(r) + 1)] = (int(c), int(r) + 1)
    for r, c in zip(*np.nonzero(above & ~below), strict=True):  # interior above: walk east
        nxt[(int(c), int(r) + 1)] = (int(c) + 1, int(r) + 1)
    left, right = m[:, :-1], m[:, 1:]
    for r, c in zip(*np.nonzero(left & ~right), strict=True):  # interior west: walk north
        nxt[(int(c) + 1, int(r))] = (int(c) + 1, int(r) + 1)
    for r, c in zip(*np.nonzero(right & ~left), strict=True):  # interior east: walk south
        nxt[(int(c) + 1, int(r) + 1)] = (int(c) + 1, int(r))
    start = min(nxt)
    ring = [start]
    p = nxt[start]
    while p != start:
        ring.append(p)
        p = nxt[p]
        if len(ring) > len(nxt):
            return None
    if len(ring) != len(nxt):  # a hole (or a second piece): more than one ring
        return None
    corners = [
        q for i, q in enumerate(ring)
        if (ring[i - 1][0] == q[0]) != (q[0] == ring[(i + 1) % len(ring)][0])  # direction changes here
    ]
    if len(corners) > max_vertices:
        return None
    return [(x + c0, y + r0) for x, y in corners]


def merge_areas(
    zones: list[ZoneBox], contacts: list[Contact], touching: list[Contact], max_vertices: int = 48
) -> tuple[list[ZoneBox], list[Contact], dict[int, list[tuple[int, int]]]]:
    """Merge adjacent machine areas (see the module docstring) connected by ``contacts`` (the
    connections); ``touching`` = every contact, also those that are no connection (a passage's
    long sides): an area touching a corridor zone in any way is not merged.
    Returns the zones (renumbered; a merged area keeps its first rectangle's entry with the union's
    bounding box and ``parts``), the contacts remapped to them (those inside a merged area dropped)
    and the ring of every merged area by its new index."""
    parent = list(range(len(zones)))
    parts = {z.index: [(z.r0, z.r1, z.c0, z.c1)] for z in zones if z.role == AREA}
    fixed = {ct.a for ct in touching if ct.a in parts and zones[ct.b].kind == "corridor"}
    rings: dict[int, list[tuple[int, int]]] = {}

    def find(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    candidates = sorted(
        (ct for ct in contacts if ct.a < ct.b and ct.a in parts and ct.b in parts),
        key=lambda ct: (-(ct.hi - ct.lo), ct.a, ct.b),
    )
    for ct in candidates:
        ra, rb = find(ct.a), find(ct.b)
        if ra == rb or ra in fixed or rb in fixed:
            continue
        if not simple_union(parts[ra] + parts[rb], max_vertices):
            continue
        keep, gone = min(ra, rb), max(ra, rb)
        parent[gone] = keep
        parts[keep] += parts.pop(gone)
    for k, ps in parts.items():
        if len(ps) > 1:
            ring = outline(ps, max_vertices)
            if ring is None:  # simple_union said it is one simple ring
                raise RuntimeError(f"merged area {k}: its outline is not one simple ring")
            rings[k] = ring
    out: list[ZoneBox] = []
    new_index: dict[int, int] = {}
    for z in zones:
        root = find(z.index)
        if root != z.index:
            continue
        new_index[z.index] = len(out)
        if z.index in rings:
            ps = parts[z.index]
            z.r0, z.r1 = min(p[0] for p in ps), max(p[1] for p in ps)
            z.c0, z.c1 = min(p[2] for p in ps), max(p[3] for p in ps)
            z.parts = ps
        z.index = len(out)
        out.append(z)
    remapped: dict[Contact, None] = {}
    for ct in contacts:
        a, b = new_index[find(ct.a)], new_index[find(ct.b)]
        if a != b:
            remapped[Contact(a, b, ct.side, ct.at, ct.lo, ct.hi)] = None
    merged_rings = {new_index[k]: ring for k, ring in rings.items()}
    return out, list(remapped), merged_rings
