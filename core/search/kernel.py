"""The Hybrid A* loop (numba): pop, test, goal test, analytic shot, expand, cost, push.

With ``stall_expansions`` > 0 the loop ends with S_STALLED after that many expansions in a row
that did not lower the least heuristic expanded by a lattice cell (``HybridAStar`` then falls
back, docs/planners.md *Stalled searches*), or after ``stall_expansions // NEAR_GOAL_STALL_SHARE``
once a forward search to an exact goal has expanded a pose within a turning radius of it (it
floods round a goal it cannot shoot into; its reversed fallback keeps the whole budget).
``time_sign`` -1 runs it reversed (real goal to real start, each motion priced in the gear it will
be driven in).

Two footprints: ``coarse`` is the exact one padded by two cells, tested every two cells along a
motion (cheap, valid because the padding covers the sweep between tests); ``exact`` is tested
every half cell. A motion the coarse test rejects is retried exactly from poses that are free
only for the exact footprint, and within ``fine_radius`` of the start or goal, so tight docking
works. Every test goes through :func:`corridor.core.collision.motion_free`.

Motion tests are lazy: a child is stored and pushed untested, and its motion is tested when it is
popped (most children of a weighted search are never popped). Where two motions reach the same
lattice state the decision is taken between tested motions, as an eager search takes it: a
cheaper child is tested before it replaces the node, and an untested node is tested before it
keeps a dearer child out."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..clock import monotonic
from ..collision import Footprint, GridTables, advance, motion_free, new_scratch, pose_collides
from ..field_search import FieldState
from ..geometry import TWO_PI, wrap_angle_scalar
from ..heap import heap_pop, heap_push
from ..reeds_shepp import MAX_SEGMENTS
from .analytic import analytic_completion, analytic_countdown, tight_goal_completion
from .costs import primitive_cost, proximity
from .heuristics import heuristic_cost
from .nodes import TESTED, UNTESTED, UNTESTED_NEAR, grown, new_nodes, primitive_of
from .params import (
    S_ANALYTIC,
    S_APPROX,
    S_EXHAUSTED,
    S_ITERATIONS,
    S_REGION,
    S_STALLED,
    S_TIMEOUT,
    KernelParams,
)

#: A forward search that came within a turning radius of its exact goal stalls after this share of
#: ``stall_expansions`` without progress.
NEAR_GOAL_STALL_SHARE = 4


@njit(cache=True, nogil=True)
def _now() -> float:
    return monotonic()  # time.perf_counter's clock; an objmode block compiled on every start


@njit(cache=True, nogil=True)
def _state_id(x, y, th, kp) -> int:
    """Lattice state (x cell, y cell, heading bin) of a local pose inside the lattice."""
    binw = TWO_PI / kp.bins
    return (int(y / kp.lattice) * kp.nx + int(x / kp.lattice)) * kp.bins + int(round(th / binw)) % kp.bins


@njit(cache=True, nogil=True)
def _in_lattice(x, y, kp) -> bool:
    return not (x < 0.0 or y < 0.0 or int(x / kp.lattice) >= kp.nx or int(y / kp.lattice) >= kp.ny)


@njit(cache=True, nogil=True)
def _primitive_free(x, y, th, turn, s, cx, cy, ct, fine, near_ends, kp, exact, coarse, grid, scratch):
    """Motion test of one primitive from a node to child pose (cx, cy, ct): (free, child_fine). Coarse first from a pose
    free for the padded footprint; exact when the node is ``fine`` or the coarse test failed
    ``near_ends`` (of the start or goal). child_fine is 1 when the end pose is free only exactly."""
    free = False
    if fine == 0:
        free = motion_free(x, y, th, turn, s, kp.radius, coarse, grid, scratch)
    if free:
        return True, 0
    if (fine != 0 or near_ends) and motion_free(x, y, th, turn, s, kp.radius, exact, grid, scratch):
        ends_fine = pose_collides(cx, cy, ct, coarse.polygon, grid.prefix, grid.distance, grid.resolution,
                                  coarse.circles, scratch)
        return True, 1 if ends_fine else 0
    return False, 0


@njit(cache=True, nogil=True)
def _test_node(pose, parent, prim, fine, check, idx, kp, exact, coarse, grid, scratch) -> bool:
    """Test the motion into node ``idx`` from its (tested, expanded) parent once; on success set
    the node's ``fine`` flag and mark it tested (node arrays as in ``Nodes``)."""
    if check[idx] == TESTED:
        return True
    par = parent[idx]
    turn, gear = primitive_of(np.int64(prim[idx]))  # one specialisation: int64
    s = gear * (kp.prim_len if turn == 0 else kp.prim_dth * kp.radius)
    free, child_fine = _primitive_free(pose[par, 0], pose[par, 1], pose[par, 2], turn, s, pose[idx, 0],
                                       pose[idx, 1], pose[idx, 2], fine[par], check[idx] == UNTESTED_NEAR, kp,
                                       exact, coarse, grid, scratch)
    if free:
        fine[idx] = child_fine
        check[idx] = TESTED
    return free


@njit(cache=True, nogil=True)
def _drop(closed, state, idx, state_node) -> None:
    """Forget a node whose motion collides: it is never expanded and frees its lattice state."""
    closed[idx] = 1
    if state_node[state[idx]] == idx + 1:
        state_node[state[idx]] = 0


@njit(cache=True, nogil=True)
def search_kernel(start, goal, kp_values, field_values, exact_values, coarse_values, tables_values, state_node,
                  cutoff):
    """The Hybrid A* search in the grid's local frame towards ``goal`` with the 2D heuristic
    field (a backward search it expands as far as it asks, aimed at its first ask, ``field_search``). ``kp_values``,
    ``field_values``, ``exact_values``, ``coarse_values`` and ``tables_values`` are the fields of
    the KernelParams, the FieldState, the exact and coarse Footprints and the GridTables as plain tuples
    (numba's dispatcher types a plain tuple's items in C; a NamedTuple argument it types in
    Python, about 5 us a search). ``state_node`` (lattice state -> node id + 1, all 0: a
    calloc'd array, so pages of states never reached are never touched) is left all 0;
    ``cutoff[0]`` is a deadline another thread may lower while the search runs (``search.cutoff``).
    Returns (status, goal_node, expansions, node poses (n, 3), parents, primitives, n, rs_types, rs_lengths)."""
    kp = KernelParams(*kp_values)  # the named tuples its callees take (compiled for these types)
    field = FieldState(*field_values)
    exact = Footprint(*exact_values)
    coarse = Footprint(*coarse_values)
    grid = GridTables(*tables_values)
    gx, gy, gt = goal[0], goal[1], goal[2]
    region = kp.goal_position_tolerance > 0.0
    n_prims = 6 if kp.allow_reverse else 3
    arc_len = kp.prim_dth * kp.radius
    rs_types = np.zeros(MAX_SEGMENTS, dtype=np.int64)
    rs_lengths = np.zeros(MAX_SEGMENTS)
    scratch = new_scratch(exact.polygon)
    exact_circles, distance, resolution = exact.circles, grid.distance, grid.resolution
    nodes = new_nodes(np.int64(4096))  # int64, not a literal: the specialisation precompile caches
    # the node arrays as locals (field access on the tuple in the loop costs reference counting)
    pose, g_of, parent, prim, state, closed, fine_of, check = nodes
    heap_keys = np.empty(4096)
    heap_items = np.empty(4096, dtype=np.int64)
    heap_size = 0

    # the start node
    sx, sy, st = start[0], start[1], wrap_angle_scalar(start[2])
    n_nodes = 1
    pose[0, 0] = sx
    pose[0, 1] = sy
    pose[0, 2] = st
    g_of[0] = 0.0
    parent[0] = -1
    prim[0] = -1
    fine_of[0] = 1 if pose_collides(sx, sy, st, coarse.polygon, grid.prefix, grid.distance, grid.resolution,
                                       coarse.circles, scratch) else 0
    check[0] = TESTED
    state[0] = _state_id(sx, sy, st, kp)
    state_node[state[0]] = 1
    h0 = heuristic_cost(sx, sy, st, gx, gy, gt, field, kp)
    heap_keys, heap_items, heap_size = heap_push(heap_keys, heap_items, np.int64(heap_size), h0, np.int64(0))

    status = S_EXHAUSTED
    goal_node = -1
    expansions = 0
    countdown = 0
    best_node = 0
    best_dist = math.hypot(gx - sx, gy - sy)
    best_h = h0  # stall detection: the least heuristic expanded, and the expansion that lowered it last
    progress_at = 0
    stall_far = kp.stall_expansions  # ... and the stall limit near the goal (a forward search to an exact goal)
    stall_near = stall_far // NEAR_GOAL_STALL_SHARE if kp.time_sign > 0.0 and not region else stall_far
    # an exact goal the padded footprint collides at (pressed against an obstacle): a shot tested
    # with that footprint ends there and fails, so only exact shots are tried, docking segment first
    goal_tight = not region and pose_collides(gx, gy, gt, coarse.polygon, grid.prefix, grid.distance,
                                              grid.resolution, coarse.circles, scratch)

    while heap_size > 0:
        # 1. pop the cheapest open node and test the motion that reached it
        f, cur, heap_size = heap_pop(heap_keys, heap_items, heap_size)
        if closed[cur] != 0:
            continue
        if not _test_node(pose, parent, prim, fine_of, check, cur, kp, exact, coarse, grid, scratch):
            _drop(closed, state, cur, state_node)
            continue
        closed[cur] = 1
        expansions += 1
        if expansions > kp.max_iterations:
            status = S_ITERATIONS
            break
        if (expansions & 63) == 0 and _now() > min(kp.deadline, cutoff[0]):
            status = S_TIMEOUT
            break
        x, y, th = pose[cur, 0], pose[cur, 1], pose[cur, 2]
        g = g_of[cur]
        fine = fine_of[cur]
        arrive_turn, arrive_dir = primitive_of(np.int64(prim[cur]))
        d_goal = math.hypot(gx - x, gy - y)
        if d_goal < best_dist:
            best_dist = d_goal
            best_node = cur

        # 2. goal test for an exact goal = 3. analytic shot: a collision-free Reeds-Shepp path
        # to the goal ends the search; tried more often as the goal gets closer
        h = f - g
        if h < best_h - kp.lattice:
            best_h = h
            progress_at = expansions
        elif stall_far > 0 and expansions - progress_at > (stall_near if best_dist < kp.radius else stall_far):
            status = S_STALLED
            break
        if countdown <= 0 or h < 2.0 * kp.lattice:
            nseg = 0
            if fine == 0 and not goal_tight:
                nseg, _cost = analytic_completion(x, y, th, arrive_dir, gx, gy, gt, kp, coarse, grid, scratch,
                                                  rs_types, rs_lengths)
            if nseg == 0 and (fine != 0 or h < kp.fine_radius):
                if goal_tight:
                    nseg, _cost = tight_goal_completion(x, y, th, arrive_dir, gx, gy, gt, kp, exact, grid, scratch,
                                                        rs_types, rs_lengths)
                else:
                    nseg, _cost = analytic_completion(x, y, th, arrive_dir, gx, gy, gt, kp, exact, grid, scratch,
                                                      rs_types, rs_lengths)
            if nseg > 0:
                status = S_ANALYTIC
                goal_node = cur
                break
            countdown = analytic_countdown(h, kp)
        countdown -= 1

        # 4. expand: the three (six with reverse) primitives
        for p in range(n_prims):
            turn, gear = primitive_of(p)
            s = gear * (kp.prim_len if turn == 0 else arc_len)
            cx, cy, ct = advance(x, y, th, turn, s, kp.radius)
            ct = wrap_angle_scalar(ct)
            if not _in_lattice(cx, cy, kp):
                continue
            sid = _state_id(cx, cy, ct, kp)
            existing = np.int64(state_node[sid]) - 1  # int64 like a popped node: one _test_node specialisation
            if existing >= 0 and closed[existing] != 0:
                continue
            # 5. cost: keep the child only if it improves its lattice state and can reach the goal
            closeness = 0.0
            if kp.cost_penalty > 0.0:
                closeness = proximity(cx, cy, ct, exact_circles, distance, resolution, kp.inflation_radius)
            cg = g + primitive_cost(abs(s), turn, gear, arrive_turn, arrive_dir, closeness, kp)
            if existing >= 0 and cg >= g_of[existing]:
                if _test_node(pose, parent, prim, fine_of, check, existing, kp, exact, coarse, grid, scratch):
                    continue  # a cheaper motion that is free holds the state
                _drop(closed, state, existing, state_node)
                existing = -1
            ch = heuristic_cost(cx, cy, ct, gx, gy, gt, field, kp)
            if ch == math.inf:
                continue
            near_ends = ch < kp.fine_radius or g < kp.fine_radius
            child_check = UNTESTED_NEAR if near_ends else UNTESTED
            child_fine = 0
            if existing >= 0 or (region and d_goal <= kp.goal_position_tolerance + kp.prim_len):
                # replacing a node, or maybe ending the search: test now
                free, child_fine = _primitive_free(x, y, th, turn, s, cx, cy, ct, fine, near_ends, kp, exact,
                                                   coarse, grid, scratch)
                if not free:
                    continue
                child_check = TESTED
            # 6. push: store (or re-open) the child's node
            if existing >= 0:
                idx = existing
            else:
                if n_nodes == g_of.shape[0]:
                    nodes = grown(nodes, np.int64(n_nodes))
                    pose, g_of, parent, prim, state, closed, fine_of, check = nodes
                idx = n_nodes
                n_nodes += 1
                state[idx] = sid
                state_node[sid] = idx + 1
            pose[idx, 0] = cx
            pose[idx, 1] = cy
            pose[idx, 2] = ct
            g_of[idx] = cg
            parent[idx] = cur
            prim[idx] = p
            fine_of[idx] = child_fine
            check[idx] = child_check
            # goal test for a goal region: any (tested) child inside it ends the search
            if region and child_check == TESTED and math.hypot(gx - cx, gy - cy) <= kp.goal_position_tolerance and \
                    abs(wrap_angle_scalar(ct - gt)) <= kp.goal_heading_tolerance:
                status = S_REGION
                goal_node = idx
                break
            heap_keys, heap_items, heap_size = heap_push(heap_keys, heap_items, heap_size, cg + ch, idx)
        if status == S_REGION:
            break

    if goal_node < 0 and kp.tolerance > 0.0 and best_dist <= kp.tolerance:
        status = S_APPROX
        goal_node = best_node
    for i in range(n_nodes):
        state_node[state[i]] = 0
    return (status, goal_node, expansions, pose[:n_nodes].copy(), parent[:n_nodes].copy(),
            prim[:n_nodes].copy(), n_nodes, rs_types, rs_lengths)
