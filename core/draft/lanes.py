"""Lane fitting: one forward lane per travel direction along each passage's centre line, and in
each junction one lane from every arm to every other arm (straight, S-bend, quarter turns of
radius ``r`` about the corners where the arm axes meet the junction's backbone), as Bezier
segments. Lanes of neighbouring zones share the node where they meet (``mouth`` nodes)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .layout import JUNCTION, PASSAGE, Contact, ZoneBox

KAPPA = 0.5522847498  # cubic Bezier handle of a quarter circle, per unit radius
Pose = tuple[float, float, float]

_IN = {"E": (-1.0, 0.0), "W": (1.0, 0.0), "N": (0.0, -1.0), "S": (0.0, 1.0)}  # entering a zone across that side


@dataclass
class Frame:
    """World coordinates of the detection grid (yaw 0): x = ox + col * res, y = oy + row * res."""

    ox: float
    oy: float
    res: float

    def box(self, z: ZoneBox) -> tuple[float, float, float, float]:
        res = self.res
        return (self.ox + z.c0 * res, self.oy + z.r0 * res, self.ox + z.c1 * res, self.oy + z.r1 * res)

    def contact_mid(self, ct: Contact) -> tuple[float, float]:
        """Midpoint of a contact's shared edge."""
        mid = 0.5 * (ct.lo + ct.hi)
        if ct.side in ("E", "W"):
            return self.ox + ct.at * self.res, self.oy + mid * self.res
        return self.ox + mid * self.res, self.oy + ct.at * self.res


@dataclass
class LaneSegment:
    """One Bezier segment of a lane, between nodes (ids assigned by ``Lanes``)."""

    id: str
    zone: str
    from_node: int
    to_node: int
    control_points: list[list[float]]


@dataclass
class Lanes:
    """Nodes (id -> (x, y)) and lanes (a lane = the segments from one mouth node to another)."""

    nodes: dict[int, tuple[float, float]] = field(default_factory=dict)
    mouths: dict[tuple[int, int], tuple[int, Pose]] = field(default_factory=dict)  # (from zone, to zone)
    lanes: list[list[LaneSegment]] = field(default_factory=list)

    def node(self, x: float, y: float) -> int:
        nid = len(self.nodes) + 1
        self.nodes[nid] = (float(x), float(y))
        return nid

    def mouth(self, a: int, b: int, pose: Pose) -> int:
        """The node where traffic crosses from zone ``a`` into zone ``b`` (created once)."""
        if (a, b) not in self.mouths:
            self.mouths[(a, b)] = (self.node(pose[0], pose[1]), pose)
        return self.mouths[(a, b)][0]


def _heading(u: tuple[float, float]) -> float:
    return math.atan2(u[1], u[0])


def _connect(p: Pose, q: Pose) -> list[list[float]] | None:
    """Control points from pose p to pose q (same heading): a line when q is straight ahead, else
    an S-bend cubic (handles a third of the distance); None when q is not ahead of p."""
    dx, dy = q[0] - p[0], q[1] - p[1]
    ux, uy = math.cos(p[2]), math.sin(p[2])
    ahead = dx * ux + dy * uy
    if ahead <= 1e-6:
        return None
    lateral = -dx * uy + dy * ux
    if abs(lateral) < 1e-6:
        return [[p[0], p[1]], [q[0], q[1]]]
    h = math.hypot(dx, dy) / 3.0
    vx, vy = math.cos(q[2]), math.sin(q[2])
    return [[p[0], p[1]], [p[0] + h * ux, p[1] + h * uy], [q[0] - h * vx, q[1] - h * vy], [q[0], q[1]]]


def _quarter(corner: tuple[float, float], u: tuple[float, float], v: tuple[float, float], r: float):
    """A quarter turn of radius r about ``corner``: from corner - r u (heading u) to corner + r v."""
    p0 = (corner[0] - r * u[0], corner[1] - r * u[1])
    p3 = (corner[0] + r * v[0], corner[1] + r * v[1])
    k = KAPPA * r
    ctrl = [list(p0), [p0[0] + k * u[0], p0[1] + k * u[1]], [p3[0] - k * v[0], p3[1] - k * v[1]], list(p3)]
    return (p0[0], p0[1], _heading(u)), (p3[0], p3[1], _heading(v)), ctrl


class LaneBuilder:
    """Builds the lanes of every passage and junction of a layout."""

    def __init__(self, zones: list[ZoneBox], contacts: list[Contact], frame: Frame, radius: float):
        self.zones, self.frame, self.r = zones, frame, radius
        self.by_zone: dict[int, list[Contact]] = {}
        for ct in contacts:
            self.by_zone.setdefault(ct.a, []).append(ct)
        self.out = Lanes()
        self._backbones: dict[int, float] = {}

    # -- mouth nodes -------------------------------------------------------------------------
    def _junction_mouths(self, j: ZoneBox) -> dict[int, tuple[Contact, str]]:
        """Place the mouth nodes of every arm of junction ``j``; returns arm zone -> (contact, role)."""
        x0, y0, x1, y1 = self.frame.box(j)
        arms = {ct.b: ct for ct in self.by_zone.get(j.index, [])}
        horizontal = j.horizontal
        ends = ("W", "E") if horizontal else ("S", "N")
        mids = {b: self.frame.contact_mid(ct) for b, ct in arms.items()}
        end_axes = [mids[b][1] if horizontal else mids[b][0] for b, ct in arms.items() if ct.side in ends]
        centre = 0.5 * (y0 + y1) if horizontal else 0.5 * (x0 + x1)
        backbone = float(np.mean(end_axes)) if end_axes else centre
        self._backbones[j.index] = backbone
        side_pos = [mids[b][0] if horizontal else mids[b][1] for b, ct in arms.items() if ct.side not in ends]
        r = self.r
        roles = {}
        for b, ct in arms.items():
            mx, my = mids[b]
            into_passage = self.zones[b].role == PASSAGE
            if ct.side == "E":
                x = max(x1, max(side_pos) + r) if (into_passage and side_pos and horizontal) else x1
                x = max(x1, backbone + r) if (into_passage and not horizontal) else x
                pos = (x, my)
            elif ct.side == "W":
                x = min(x0, min(side_pos) - r) if (into_passage and side_pos and horizontal) else x0
                x = min(x0, backbone - r) if (into_passage and not horizontal) else x
                pos = (x, my)
            elif ct.side == "N":
                y = max(y1, max(side_pos) + r) if (into_passage and side_pos and not horizontal) else y1
                y = max(y1, backbone + r) if (into_passage and horizontal) else y
                pos = (mx, y)
            else:
                y = min(y0, min(side_pos) - r) if (into_passage and side_pos and not horizontal) else y0
                y = min(y0, backbone - r) if (into_passage and horizontal) else y
                pos = (mx, y)
            uin = _IN[ct.side]
            uout = (-uin[0], -uin[1])
            self.out.mouth(b, j.index, (pos[0], pos[1], _heading(uin)))
            self.out.mouth(j.index, b, (pos[0], pos[1], _heading(uout)))
            roles[b] = (ct, "end" if ct.side in ends else "side")
        return roles

    def _edge_mouths(self, p: ZoneBox, ct: Contact) -> None:
        """Mouth nodes on the shared edge of ``p`` and a neighbour that is not a junction."""
        mx, my = self.frame.contact_mid(ct)
        uin = _IN[ct.side]
        self.out.mouth(ct.b, p.index, (mx, my, _heading(uin)))
        self.out.mouth(p.index, ct.b, (mx, my, _heading((-uin[0], -uin[1]))))

    # -- lanes ---------------------------------------------------------------------------------
    def build(self) -> Lanes:
        junctions = [z for z in self.zones if z.role == JUNCTION]
        arms = {j.index: self._junction_mouths(j) for j in junctions}
        for j in junctions:
            self._junction_lanes(j, arms[j.index])
        for p in self.zones:
            if p.role == PASSAGE:
                self._passage_lanes(p)
        return self.out

    def _pose(self, a: int, b: int) -> tuple[int, Pose]:
        return self.out.mouths[(a, b)]

    def _emit(self, zone: ZoneBox, label: str, start: int, end: int, pieces: list[list[list[float]]]) -> None:
        """A lane of ``pieces`` (control point lists) from node ``start`` to node ``end``."""
        segs = []
        prev = start
        for k, ctrl in enumerate(pieces):
            last = k == len(pieces) - 1
            nxt = end if last else self.out.node(*ctrl[-1])
            sid = label if len(pieces) == 1 else f"{label}.{k + 1}"
            segs.append(LaneSegment(sid, zone.id, prev, nxt, ctrl))
            prev = nxt
        self.out.lanes.append(segs)

    def _passage_lanes(self, p: ZoneBox) -> None:
        lo_side, hi_side = ("W", "E") if p.horizontal else ("S", "N")
        ends = {}
        for ct in self.by_zone.get(p.index, []):
            if ct.side in (lo_side, hi_side):
                if self.zones[ct.b].role != JUNCTION:
                    self._edge_mouths(p, ct)
                ends[ct.side] = ct
        if len(ends) < 2:
            return
        a, b = ends[lo_side].b, ends[hi_side].b
        for src, dst in ((a, b), (b, a)):
            n0, s = self._pose(src, p.index)
            n1, e = self._pose(p.index, dst)
            ctrl = _connect(s, e)
            if ctrl is not None and abs(math.cos(s[2] - e[2]) - 1.0) < 1e-9:
                self._emit(p, f"{p.id}:{self.zones[src].id}>{self.zones[dst].id}", n0, n1, [ctrl])

    def _junction_lanes(self, j: ZoneBox, roles: dict[int, tuple[Contact, str]]) -> None:
        for a, (ca, ra) in roles.items():
            for b, (cb, rb) in roles.items():
                if a == b:
                    continue
                n0, s = self._pose(a, j.index)
                n1, e = self._pose(j.index, b)
                pieces = self._route(j, s, e, ca, ra, cb, rb)
                if pieces:
                    self._emit(j, f"{j.id}:{self.zones[a].id}>{self.zones[b].id}", n0, n1, pieces)

    def _route(self, j, s: Pose, e: Pose, ca: Contact, ra: str, cb: Contact, rb: str):
        """Pieces from pose s (entering through arm a) to pose e (leaving through arm b), or None."""
        r = self.r
        uin = _IN[ca.side]
        uout = (-_IN[cb.side][0], -_IN[cb.side][1])
        along = (lambda pose: pose[0]) if j.horizontal else (lambda pose: pose[1])
        back = self._backbone_of(j)
        corner = (lambda t: (t, back)) if j.horizontal else (lambda t: (back, t))
        if ra == "end" and rb == "end":
            if ca.side == cb.side:
                return None
            ctrl = _connect(s, e)
            return [ctrl] if ctrl else None
        keys: list[tuple[Pose, Pose, list]] = []  # turns in driving order
        if ra == "side" and rb == "end":
            keys.append(_quarter(corner(along(s)), uin, uout, r))
        elif ra == "end" and rb == "side":
            keys.append(_quarter(corner(along(e)), uin, uout, r))
        else:
            ta, tb = along(s), along(e)
            if ca.side != cb.side and abs(ta - tb) < 0.05:
                ctrl = _connect(s, e)
                return [ctrl] if ctrl else None
            if abs(ta - tb) < 2 * r:
                return None
            sign = 1.0 if tb > ta else -1.0
            mid = (sign, 0.0) if j.horizontal else (0.0, sign)
            keys.append(_quarter(corner(ta), uin, mid, r))
            keys.append(_quarter(corner(tb), mid, uout, r))
        pieces = []
        cursor = s
        for t0, t1, ctrl in keys:
            if math.hypot(t0[0] - cursor[0], t0[1] - cursor[1]) > 1e-6:
                link = _connect(cursor, t0)
                if link is None:
                    return None
                pieces.append(link)
            pieces.append(ctrl)
            cursor = t1
        if math.hypot(e[0] - cursor[0], e[1] - cursor[1]) > 1e-6:
            link = _connect(cursor, e)
            if link is None:
                return None
            pieces.append(link)
        return pieces

    def _backbone_of(self, j: ZoneBox) -> float:
        return self._backbones[j.index]
