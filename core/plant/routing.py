"""Zone routing: Dijkstra over the route graph (and the next shortest routes, for the
fewest-manoeuvre alternatives), with a start or goal inside a chained corridor joined at its
neighbours, and the area-to-area edge weight.

A start or goal inside a corridor that has chains is not a node of the route graph. Instead of
copying the graph per request, each route graph gets one companion graph (built once, kept while
the route graph lives) holding every chained corridor as a node with its "leave" edges (corridor
-> neighbour) and "enter" edges (neighbour -> corridor); the edge-weight function of a request
opens only the leave edges of its start corridor and the enter edges of its goal corridor, so no
route passes through a corridor area. With the endpoint's heading known (``EndHeading``), a mouth
that would make the vehicle turn round in its corridor (leaving through the mouth behind the start
heading, entering through the mouth ahead of the goal heading) costs ``turn_price`` more.

The functions take the plant's graphs and maps as arguments (no Plant import), so ``model`` can
delegate ``Plant.route`` here and ``build`` can weigh edges without a cycle."""

from __future__ import annotations

import math
import threading
import weakref
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

import networkx as nx
import numpy as np

from ..zones import Opening, Zone
from .route_search import route_arrays, shortest_route

ChainKey = tuple[str, str, str]
Openings = Mapping[frozenset, Opening]  # an opening per pair of touching zones
Zones = Mapping[str, Zone]
Chains = Iterable[ChainKey]


@dataclass(frozen=True)
class EndHeading:
    """Where a start or goal pose lies and the price of a turn-round in its corridor (metres)."""

    x: float
    y: float
    theta: float
    turn_price: float


def area_edge_weight(zones: Zones, openings: Openings, a: str, b: str) -> float:
    """Centroid of ``a`` -> midpoint of the a-b opening -> centroid of ``b`` (through the centroid
    midpoint when there is no opening)."""
    op = openings.get(frozenset((a, b)))
    mid = op.midpoint if op is not None else 0.5 * (zones[a].centroid + zones[b].centroid)
    return float(np.hypot(*(zones[a].centroid - mid)) + np.hypot(*(mid - zones[b].centroid)))


def zone_route(route_graph: nx.DiGraph, topology: nx.Graph, openings: Openings, chains: Chains, zones: Zones,
               start_area: str, goal_area: str, banned: Chains = (), start_heading: EndHeading | None = None,
               goal_heading: EndHeading | None = None) -> list[Any] | None:
    """Dijkstra from ``start_area`` to ``goal_area``: a list of area ids and chain keys
    ``(corridor, from, to)``, or None when they are not connected. A start or goal inside a
    corridor that has chains enters the graph at that corridor's neighbours (priced by its
    heading when given); ``banned`` nodes are not used."""
    if start_area == goal_area:
        return [start_area]
    stamp = _stamp(route_graph, topology, openings)
    if start_area in route_graph and goal_area in route_graph:  # the arrays' Dijkstra: networkx's route, faster
        return shortest_route(route_arrays(route_graph, stamp), start_area, goal_area, banned)
    graph, virtual = _companion(route_graph, topology, openings, chains, zones)
    turns = _turns(topology, openings, virtual, start_area, goal_area, start_heading, goal_heading)
    return shortest_route(route_arrays(graph, stamp, virtual), start_area, goal_area, banned, True, *turns)


def zone_routes(route_graph: nx.DiGraph, topology: nx.Graph, openings: Openings, chains: Chains, zones: Zones,
                start_area: str, goal_area: str, count: int, banned: Chains = (),
                start_heading: EndHeading | None = None, goal_heading: EndHeading | None = None) -> list[list[Any]]:
    """Up to ``count`` loop-free routes from ``start_area`` to ``goal_area`` in order of weight
    (the first is ``zone_route``'s; ties in the order networkx's Yen search gives, which is
    deterministic for a given graph). Later routes differ in a zone, a corridor, a corridor mouth
    or a chain (another pair of mouths of a corridor with junctions)."""
    if start_area == goal_area:
        return [[start_area]]
    graph, weight = _graph_for(route_graph, topology, openings, chains, zones, start_area, goal_area, banned,
                               start_heading, goal_heading)
    out: list[list[Any]] = []
    try:
        for route in nx.shortest_simple_paths(graph, start_area, goal_area, weight=weight):
            out.append(route)
            if len(out) >= count:
                break
    except (nx.NetworkXNoPath, nx.NodeNotFound):
        pass
    return out


def turn_side(openings: Openings, corridor: str, neighbours: Iterable[str], end: EndHeading,
              role: str) -> frozenset[str]:
    """The neighbours of ``corridor`` whose mouth makes the vehicle turn round: for a start, the
    mouths behind its heading; for a goal, the mouths ahead of it."""
    return turn_side_of(corridor_mouths(openings, corridor, neighbours), end, role)


def corridor_mouths(openings: Openings, corridor: str,
                    neighbours: Iterable[str]) -> tuple[tuple[str, float, float], ...]:
    """(neighbour, opening midpoint x, y) of each neighbour of ``corridor`` it has an opening to."""
    out = []
    for nb in neighbours:
        op = openings.get(frozenset((corridor, nb)))
        if op is not None:
            mx, my = op.midpoint.tolist()  # Python floats: the same arithmetic as on numpy scalars, cheaper
            out.append((nb, mx, my))
    return tuple(out)


def turn_side_of(mouths: Iterable[tuple[str, float, float]], end: EndHeading, role: str) -> frozenset[str]:
    """``turn_side`` of a corridor's ``corridor_mouths``."""
    c, s = math.cos(end.theta), math.sin(end.theta)
    x, y, goal = end.x, end.y, role == "goal"
    out = []
    for nb, mx, my in mouths:
        if ((mx - x) * c + (my - y) * s > 0.0) == goal:
            out.append(nb)
    return frozenset(out)


def prepare_companion(route_graph, topology, openings, chains, zones) -> None:
    """Build the route graph's companion and both graphs' arrays (``route_search``) now
    (``Plant.prepare_routing``), not on the first request that needs them."""
    graph, virtual = _companion(route_graph, topology, openings, chains, zones)
    stamp = _stamp(route_graph, topology, openings)
    route_arrays(route_graph, stamp)
    route_arrays(graph, stamp, virtual)


def _stamp(route_graph, topology, openings) -> tuple[int, int, int]:
    """What tells a rebuilt plant's graphs from the ones a companion or arrays were made of, in O(1)
    (as ``Plant._heading_key``; the graphs are not changed after the plant is built)."""
    return len(route_graph), len(topology), len(openings)


_COMPANIONS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
_LOCK = threading.Lock()


def _companion(route_graph, topology, openings, chains, zones) -> tuple[nx.DiGraph, frozenset[str]]:
    """The route graph plus every chained corridor with its leave and enter edges (built once per
    route graph and size; edge data ``weight``, ``role`` 'leave' or 'enter' and ``via`` the
    neighbour zone)."""
    stamp = _stamp(route_graph, topology, openings)
    with _LOCK:
        found = _COMPANIONS.get(route_graph)
    if found is not None and found[0] == stamp:
        return found[1], found[2]
    graph = route_graph.copy()
    by_corridor: dict[str, list[ChainKey]] = {}
    for key in chains:
        by_corridor.setdefault(key[0], []).append(key)
    virtual = frozenset(z for z in zones if z not in route_graph and z in topology)
    for zid in virtual:
        for nb in topology.neighbors(zid):
            if frozenset((zid, nb)) not in openings:
                continue
            w = area_edge_weight(zones, openings, zid, nb)
            if nb in route_graph:
                graph.add_edge(zid, nb, weight=w, role="leave", via=nb)
                graph.add_edge(nb, zid, weight=w, role="enter", via=nb)
            for key in by_corridor.get(nb, ()):
                if key[1] == zid:
                    graph.add_edge(zid, key, weight=w, role="leave", via=nb)
                if key[2] == zid:
                    graph.add_edge(key, zid, weight=w, role="enter", via=nb)
    with _LOCK:
        _COMPANIONS[route_graph] = (stamp, graph, virtual)
    return graph, virtual


def _graph_for(route_graph: nx.DiGraph, topology: nx.Graph, openings: Openings, chains: Chains, zones: Zones,
               start_area: str, goal_area: str, banned: Chains, start_heading: EndHeading | None,
               goal_heading: EndHeading | None):
    """The graph to search (the route graph itself, or its companion when the start or goal is a
    chained corridor) and the edge-weight function that hides ``banned`` nodes and every corridor
    area but the start's (left only) and the goal's (entered only)."""
    banned = set(banned)
    if start_area in route_graph and goal_area in route_graph:

        def plain(u, v, data):
            if v in banned or u in banned:
                return None
            return data["weight"]

        return route_graph, plain
    graph, virtual = _companion(route_graph, topology, openings, chains, zones)
    start_turn, start_price, goal_turn, goal_price = _turns(topology, openings, virtual, start_area, goal_area,
                                                            start_heading, goal_heading)

    def weight(u, v, data):
        if v in banned or u in banned:
            return None
        if u in virtual:
            if u != start_area:
                return None
            return data["weight"] + (start_price if data["via"] in start_turn else 0.0)
        if v in virtual:
            if v != goal_area:
                return None
            return data["weight"] + (goal_price if data["via"] in goal_turn else 0.0)
        return data["weight"]

    return graph, weight


def _turns(topology, openings, virtual, start_area, goal_area, start_heading, goal_heading):
    """(start turn-round mouths, their price, goal turn-round mouths, their price) of a request
    whose start or goal is a chained corridor (``virtual``); empty and 0.0 where no heading applies."""
    start_turn = goal_turn = frozenset()
    start_price = goal_price = 0.0
    if start_heading is not None and start_area in virtual:
        start_turn = turn_side(openings, start_area, topology.neighbors(start_area), start_heading, "start")
        start_price = start_heading.turn_price
    if goal_heading is not None and goal_area in virtual:
        goal_turn = turn_side(openings, goal_area, topology.neighbors(goal_area), goal_heading, "goal")
        goal_price = goal_heading.turn_price
    return start_turn, start_price, goal_turn, goal_price
