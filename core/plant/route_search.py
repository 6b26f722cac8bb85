"""Zone-route Dijkstra on adjacency arrays (plain Python up to ``PURE_PYTHON_NODES`` nodes, numba
above), built once per route graph (``Plant.prepare_routing``):
what ``networkx.dijkstra_path`` with ``routing``'s edge-weight functions returns, without a
Python call per edge, so a new pair of areas costs microseconds per zone reached, not a Python
weight callback per edge (tens of milliseconds on a drafted plant of a thousand zones).

The same route, not only one as short: nodes leave the queue in networkx's order (distance, then
the order they were pushed), successors are scanned in the graph's adjacency order, a node's
predecessor is the one that last lowered its tentative distance, and every distance is the same
sum of the same floats (an edge's weight plus a turn-round price or 0.0)."""

from __future__ import annotations

import heapq
import math
import threading
import weakref
from dataclasses import dataclass
from typing import Any

import networkx as nx
import numpy as np
from numba import njit


@dataclass(frozen=True)
class RouteArrays:
    """A route graph as arrays: node ``i`` is ``nodes[i]``; its out-edges are
    ``indptr[i]:indptr[i + 1]`` of ``targets``, ``weights`` and ``via`` (the edge's ``via`` zone as
    an index of ``via_index``, -1 without one), in adjacency order; ``virtual[i]`` 1 for a chained
    corridor of a companion graph (entered or left only by the request's own start or goal)."""

    nodes: list[Any]
    index: dict[Any, int]
    via_index: dict[Any, int]
    indptr: np.ndarray
    targets: np.ndarray
    weights: np.ndarray
    via: np.ndarray
    virtual: np.ndarray
    adjacency: tuple = ()  # per node: ((target, weight, via), ...) in adjacency order, for the pure-Python queue


def build_route_arrays(graph: nx.DiGraph, virtual: frozenset = frozenset()) -> RouteArrays:
    """The arrays of ``graph`` (edge data ``weight`` and optional ``via``)."""
    nodes = list(graph.nodes)
    index = {node: i for i, node in enumerate(nodes)}
    indptr = np.zeros(len(nodes) + 1, dtype=np.int64)
    targets, weights, via = [], [], []
    via_index: dict[Any, int] = {}
    for i, node in enumerate(nodes):
        for succ, data in graph._adj[node].items():  # noqa: SLF001 - networkx's own adjacency order
            targets.append(index[succ])
            weights.append(float(data["weight"]))
            via.append(via_index.setdefault(data["via"], len(via_index)) if "via" in data else -1)
        indptr[i + 1] = len(targets)
    flags = np.zeros(len(nodes), dtype=np.uint8)
    for node in virtual:
        if node in index:
            flags[index[node]] = 1
    adjacency = tuple(tuple(zip(targets[indptr[i]:indptr[i + 1]], weights[indptr[i]:indptr[i + 1]],
                                via[indptr[i]:indptr[i + 1]], strict=True)) for i in range(len(nodes)))
    return RouteArrays(nodes, index, via_index, indptr, np.array(targets, dtype=np.int64),
                       np.array(weights, dtype=np.float64), np.array(via, dtype=np.int64), flags, adjacency)


PURE_PYTHON_NODES = 400
"""Route graphs up to this many nodes use the plain-Python queue: as fast there (0.09 ms against
0.13 ms per route on the default plant) and nothing to compile before a small plant is ``ready``;
bigger (drafted) graphs use the numba kernel (1.6 ms against 17 ms per route at 1,104 areas)."""
_ARRAYS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
_LOCK = threading.Lock()


def route_arrays(graph: nx.DiGraph, stamp: tuple, virtual: frozenset = frozenset()) -> RouteArrays:
    """``build_route_arrays`` of ``graph``, kept while the graph lives and its ``stamp`` holds."""
    with _LOCK:
        found = _ARRAYS.get(graph)
    if found is not None and found[0] == stamp:
        return found[1]
    arrays = build_route_arrays(graph, virtual)
    with _LOCK:
        _ARRAYS[graph] = (stamp, arrays)
    return arrays


def shortest_route(arrays: RouteArrays, source: Any, target: Any, banned=(), companion: bool = False,
                   start_turn: frozenset = frozenset(), start_price: float = 0.0,
                   goal_turn: frozenset = frozenset(), goal_price: float = 0.0) -> list[Any] | None:
    """The route ``nx.dijkstra_path`` gives from ``source`` to ``target`` (None when there is none)
    with ``routing``'s weights: ``banned`` nodes hidden; on a ``companion`` graph a virtual node is
    left only by the source (plus ``start_price`` through a ``start_turn`` mouth) and entered only
    as the target (plus ``goal_price`` through a ``goal_turn`` mouth)."""
    index = arrays.index
    if source not in index or target not in index:
        return None

    def mask(names, where: dict[Any, int]) -> np.ndarray:
        out = np.zeros(max(1, len(where)), dtype=np.uint8)
        for name in names:
            i = where.get(name)
            if i is not None:
                out[i] = 1
        return out

    vias = arrays.via_index
    if len(arrays.nodes) <= PURE_PYTHON_NODES:
        names = set(banned)
        parent = _dijkstra_lists(arrays, {index[n] for n in names if n in index}, index[source], index[target],
                                 companion, {vias[n] for n in start_turn if n in vias}, float(start_price),
                                 {vias[n] for n in goal_turn if n in vias}, float(goal_price))
    else:
        parent = _dijkstra(arrays.indptr, arrays.targets, arrays.weights, arrays.via, arrays.virtual,
                           mask(banned, index), index[source], index[target], companion,
                           mask(start_turn, vias), float(start_price), mask(goal_turn, vias), float(goal_price))
    if parent[index[target]] == -2:
        return None
    route, at = [], index[target]
    while at >= 0:
        route.append(arrays.nodes[at])
        at = parent[at]
    route.reverse()
    return route


@njit(cache=True, nogil=True)
def _dijkstra(indptr, targets, weights, via, virtual, banned, source, target, companion, start_turn, start_price,
              goal_turn, goal_price):
    """Predecessors (-1 the source, -2 not reached) of networkx's Dijkstra from ``source``,
    stopped when ``target`` leaves the queue; the queue is a binary heap on (distance, push count)."""
    n = indptr.shape[0] - 1
    parent = np.full(n, -2, dtype=np.int64)
    seen = np.full(n, np.inf)
    done = np.zeros(n, dtype=np.uint8)
    cap = 64
    keys = np.empty(cap)
    order = np.empty(cap, dtype=np.int64)
    items = np.empty(cap, dtype=np.int64)
    size = 0
    pushed = 0
    parent[source] = -1
    seen[source] = 0.0
    keys[0], order[0], items[0] = 0.0, 0, source
    size, pushed = 1, 1
    while size > 0:
        d, v = keys[0], items[0]
        size -= 1
        if size > 0:  # sift the last entry down from the root
            k, o, it = keys[size], order[size], items[size]
            i = 0
            while True:
                c = 2 * i + 1
                if c >= size:
                    break
                if c + 1 < size and (keys[c + 1] < keys[c] or (keys[c + 1] == keys[c] and order[c + 1] < order[c])):
                    c += 1
                if keys[c] < k or (keys[c] == k and order[c] < o):
                    keys[i], order[i], items[i] = keys[c], order[c], items[c]
                    i = c
                else:
                    break
            keys[i], order[i], items[i] = k, o, it
        if done[v]:
            continue
        done[v] = 1
        if v == target:
            break
        for e in range(indptr[v], indptr[v + 1]):
            u = targets[e]
            if banned[u] or banned[v]:
                continue
            cost = weights[e]
            if companion:
                if virtual[v]:
                    if v != source:
                        continue
                    cost = cost + (start_price if via[e] >= 0 and start_turn[via[e]] else 0.0)
                elif virtual[u]:
                    if u != target:
                        continue
                    cost = cost + (goal_price if via[e] >= 0 and goal_turn[via[e]] else 0.0)
            vu = d + cost
            if done[u]:
                continue
            if vu < seen[u]:
                seen[u] = vu
                parent[u] = v
                if size == cap:
                    cap *= 2
                    keys2, order2, items2 = np.empty(cap), np.empty(cap, dtype=np.int64), np.empty(cap, dtype=np.int64)
                    keys2[:size], order2[:size], items2[:size] = keys[:size], order[:size], items[:size]
                    keys, order, items = keys2, order2, items2
                i = size  # sift up
                size += 1
                while i > 0:
                    p = (i - 1) // 2
                    if keys[p] < vu or (keys[p] == vu and order[p] < pushed):
                        break
                    keys[i], order[i], items[i] = keys[p], order[p], items[p]
                    i = p
                keys[i], order[i], items[i] = vu, pushed, u
                pushed += 1
    return parent


def _dijkstra_lists(arrays: RouteArrays, banned: set[int], source: int, target: int, companion: bool,
                    start_turn: set[int], start_price: float, goal_turn: set[int], goal_price: float) -> list[int]:
    """``_dijkstra`` in plain Python over ``arrays.adjacency``: a zone graph has hundreds to a few
    thousand nodes, so a heap of (distance, push count, node) tuples costs about a millisecond
    and nothing to compile before ``ready``."""
    parent = [-2] * len(arrays.nodes)
    seen = [math.inf] * len(arrays.nodes)
    done = bytearray(len(arrays.nodes))
    virtual = arrays.virtual.tobytes()
    adjacency = arrays.adjacency
    parent[source] = -1
    seen[source] = 0.0
    queue = [(0.0, 0, source)]
    pushed = 1
    pop, push = heapq.heappop, heapq.heappush
    while queue:
        d, _, v = pop(queue)
        if done[v]:
            continue
        done[v] = 1
        if v == target:
            break
        if v in banned:
            continue
        left_virtual = companion and virtual[v]
        if left_virtual and v != source:
            continue
        for u, cost, via in adjacency[v]:
            if u in banned:
                continue
            if companion:
                if left_virtual:
                    cost = cost + (start_price if via >= 0 and via in start_turn else 0.0)
                elif virtual[u]:
                    if u != target:
                        continue
                    cost = cost + (goal_price if via >= 0 and via in goal_turn else 0.0)
            if done[u]:
                continue
            vu = d + cost
            if vu < seen[u]:
                seen[u] = vu
                parent[u] = v
                push(queue, (vu, pushed, u))
                pushed += 1
    return parent
