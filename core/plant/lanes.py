"""Lanes: joining sampled segment poses into one chain, and the shortest lane path through a run
of consecutive corridors (``Plant.corridor_run``). No plant import: callers pass the segments."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import networkx as nx
import numpy as np

ChainKey = tuple[str, str, str]


def concat_segment_poses(segs: Sequence[Any]) -> np.ndarray:
    """The sampled poses of consecutive segments as one array (shared end poses once; the
    direction flag of each joint pose is the next segment's)."""
    chunks = []
    for i, seg in enumerate(segs):
        poses = seg.poses.copy()
        if i + 1 < len(segs):
            poses[-1, 3] = segs[i + 1].direction
        chunks.append(poses if i == 0 else poses[1:])
    return np.vstack(chunks)


def shortest_run(
    segments: Mapping[str, Any],
    lane_starts: Mapping[tuple[str, str], list[int]],
    lane_ends: Mapping[tuple[str, str], list[int]],
    keys: Sequence[ChainKey],
) -> list[list[Any]] | None:
    """The shortest path over the corridor segments of the corridors in ``keys`` from a lane start
    at mouth ``keys[0][1]`` of the first corridor to a lane end at mouth ``keys[-1][2]`` of the last,
    as one list of segments per corridor; None when no path visits exactly these corridors in order."""
    corridors = [k[0] for k in keys]
    allowed = set(corridors)
    graph = nx.DiGraph()
    best: dict[tuple[int, int], Any] = {}
    for seg in segments.values():
        if seg.kind != "corridor" or seg.zone not in allowed:
            continue
        edge = (seg.from_node, seg.to_node)
        if edge not in best or best[edge].curve.length > seg.curve.length:
            best[edge] = seg
            graph.add_edge(*edge, length=seg.curve.length)
    sources = [n for n in lane_starts.get((keys[0][0], keys[0][1]), []) if n in graph]
    targets = set(lane_ends.get((keys[-1][0], keys[-1][2]), []))
    if not sources or not targets:
        return None
    lengths, routes = nx.multi_source_dijkstra(graph, sources, weight="length")
    reached = sorted((lengths[t], t) for t in targets if t in lengths)
    if not reached:
        return None
    nodes = routes[reached[0][1]]
    groups: list[list[Any]] = []
    for u, v in zip(nodes, nodes[1:], strict=False):
        seg = best[(u, v)]
        if groups and groups[-1][0].zone == seg.zone:
            groups[-1].append(seg)
        else:
            groups.append([seg])
    if [g[0].zone for g in groups] != corridors:
        return None
    return groups
