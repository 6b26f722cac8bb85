"""The search nodes: parallel arrays indexed by node id (one node per visited lattice state),
grown by doubling. A primitive index p encodes turn = p % 3 - 1 and gear = +1 (p < 3) or -1."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit


class Nodes(NamedTuple):
    """Node arrays: pose (n, 3) local frame, cost so far, parent id, primitive that reached the
    node (-1 at the start), lattice state id, closed flag, ``fine`` (1: the pose is free only
    for the exact footprint, so motions from it are tested exactly) and ``check``: whether the
    motion from the parent is tested yet (UNTESTED, UNTESTED_NEAR: near the start or goal, or
    TESTED; a node is stored before its motion is tested, see the kernel)."""

    pose: np.ndarray
    g: np.ndarray
    parent: np.ndarray
    prim: np.ndarray
    state: np.ndarray
    closed: np.ndarray
    fine: np.ndarray
    check: np.ndarray


UNTESTED, UNTESTED_NEAR, TESTED = 0, 1, 2


@njit(cache=True, nogil=True)
def new_nodes(capacity: int) -> Nodes:
    """Empty node arrays for ``capacity`` nodes."""
    return Nodes(np.empty((capacity, 3)), np.empty(capacity), np.empty(capacity, dtype=np.int32),
                 np.empty(capacity, dtype=np.int8), np.empty(capacity, dtype=np.int64),
                 np.zeros(capacity, dtype=np.uint8), np.zeros(capacity, dtype=np.uint8),
                 np.zeros(capacity, dtype=np.uint8))


@njit(cache=True, nogil=True)
def grown(nodes: Nodes, used: int) -> Nodes:
    """Node arrays of twice the capacity holding the first ``used`` nodes (one loop: a generic
    per-dtype helper or slice copies compile several specialisations, seconds on a cold start)."""
    big = new_nodes(2 * used)
    for i in range(used):
        big.pose[i, 0] = nodes.pose[i, 0]
        big.pose[i, 1] = nodes.pose[i, 1]
        big.pose[i, 2] = nodes.pose[i, 2]
        big.g[i] = nodes.g[i]
        big.parent[i] = nodes.parent[i]
        big.prim[i] = nodes.prim[i]
        big.state[i] = nodes.state[i]
        big.closed[i] = nodes.closed[i]
        big.fine[i] = nodes.fine[i]
        big.check[i] = nodes.check[i]
    return big


@njit(cache=True, nogil=True)
def primitive_of(p: int):
    """(turn, gear) of primitive index ``p``; (0, 0) for -1 (the start node)."""
    if p < 0:
        return 0, 0
    return (p % 3) - 1, (1 if p < 3 else -1)
