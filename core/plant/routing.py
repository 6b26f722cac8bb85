"""Zone routing: Dijkstra over the route graph (and the next shortest routes, for the
fewest-manoeuvre alternatives), with the graph augmented for a start or goal inside a chained
corridor, and the area-to-area edge weight.

The functions take the plant's graphs and maps as arguments (no Plant import), so ``model`` can
delegate ``Plant.route`` here and ``build`` can weigh edges without a cycle."""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

import networkx as nx
import numpy as np

from ..zones import Opening, Zone

ChainKey = tuple[str, str, str]


def area_edge_weight(zones: Mapping[str, Zone], openings: Mapping[frozenset, Opening], a: str, b: str) -> float:
    """Centroid of ``a`` -> midpoint of the a-b opening -> centroid of ``b`` (through the centroid
    midpoint when there is no opening)."""
    op = openings.get(frozenset((a, b)))
    mid = op.midpoint if op is not None else 0.5 * (zones[a].centroid + zones[b].centroid)
    return float(np.hypot(*(zones[a].centroid - mid)) + np.hypot(*(mid - zones[b].centroid)))


def zone_route(
    route_graph: nx.DiGraph,
    topology: nx.Graph,
    openings: Mapping[frozenset, Opening],
    chains: Iterable[ChainKey],
    zones: Mapping[str, Zone],
    start_area: str,
    goal_area: str,
    banned: Iterable[ChainKey] = (),
) -> list[Any] | None:
    """Dijkstra from ``start_area`` to ``goal_area``: a list of area ids and chain keys
    ``(corridor, from, to)``, or None when they are not connected. A start or goal inside a
    corridor that has chains enters the graph at that corridor's neighbours; ``banned`` nodes
    are not used."""
    if start_area == goal_area:
        return [start_area]
    graph, weight = _graph_for(route_graph, topology, openings, chains, zones, start_area, goal_area, banned)
    try:
        return nx.dijkstra_path(graph, start_area, goal_area, weight=weight)
    except (nx.NetworkXNoPath, nx.NodeNotFound):
        return None


def zone_routes(
    route_graph: nx.DiGraph,
    topology: nx.Graph,
    openings: Mapping[frozenset, Opening],
    chains: Iterable[ChainKey],
    zones: Mapping[str, Zone],
    start_area: str,
    goal_area: str,
    count: int,
    banned: Iterable[ChainKey] = (),
) -> list[list[Any]]:
    """Up to ``count`` loop-free routes from ``start_area`` to ``goal_area`` in order of weight
    (the first is ``zone_route``'s; ties in the order networkx's Yen search gives, which is
    deterministic for a given graph). Later routes differ in a zone, a corridor, a corridor mouth
    or a chain (another pair of mouths of a corridor with junctions)."""
    if start_area == goal_area:
        return [[start_area]]
    graph, weight = _graph_for(route_graph, topology, openings, chains, zones, start_area, goal_area, banned)
    out: list[list[Any]] = []
    try:
        for route in nx.shortest_simple_paths(graph, start_area, goal_area, weight=weight):
            out.append(route)
            if len(out) >= count:
                break
    except (nx.NetworkXNoPath, nx.NodeNotFound):
        pass
    return out


def _graph_for(
    route_graph: nx.DiGraph,
    topology: nx.Graph,
    openings: Mapping[frozenset, Opening],
    chains: Iterable[ChainKey],
    zones: Mapping[str, Zone],
    start_area: str,
    goal_area: str,
    banned: Iterable[ChainKey],
):
    """The route graph with a start or goal inside a chained corridor joined at its neighbours,
    and the edge-weight function that hides ``banned`` nodes."""
    banned = set(banned)
    graph = route_graph
    extra = [z for z in (start_area, goal_area) if z not in graph]
    if extra:
        graph = graph.copy()
        chain_keys = list(chains)
        for zid in extra:
            for nb in topology.neighbors(zid):
                if frozenset((zid, nb)) not in openings:
                    continue
                w = area_edge_weight(zones, openings, zid, nb)
                if nb in route_graph:
                    if zid == start_area:
                        graph.add_edge(zid, nb, weight=w)
                    if zid == goal_area:
                        graph.add_edge(nb, zid, weight=w)
                for key in chain_keys:
                    if key[0] == nb and zid == start_area and key[1] == zid:
                        graph.add_edge(zid, key, weight=w)
                    if key[0] == nb and zid == goal_area and key[2] == zid:
                        graph.add_edge(key, zid, weight=w)

    def weight(u, v, data):
        if v in banned or u in banned:
            return None
        return data["weight"]

    return graph, weight
