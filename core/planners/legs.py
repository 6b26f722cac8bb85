"""One Hybrid A* leg of a plan: from the request's memo, the leg cache, the profile's prepared
legs (docs/planners.md, Prepared legs) or a search; a failed leg raises ``LegFailedError``."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..leg_store import PreparedLeg
from ..part_geometry import PartGeometry, leg_geometry
from ..path import Path, PathPart
from ..request import Pose
from ..search import HybridAStar, PlanStatus, SearchResult
from .context import Context, RouteInputs, past
from .poses import pose3, same_pose
from .results import LegKey

#: Why a leg not searched because the request was already late failed.
LATE = "the request's deadline passed before this leg"


@dataclass
class LegFailedError(Exception):
    """The Hybrid A* leg ``label`` (the ``index``-th of its assembly) found no path: ``result``
    says why; ``corridor`` is the corridor next to it (the one it enters or leaves), if known."""

    label: str
    result: SearchResult
    index: int
    corridor: str | None = None


def run_leg(ctx: Context, start: Pose, goal: Pose, tol: float, label: str, index: int, pos_tol: float = 0.0,
            exhaustive: bool = True) -> Path:
    """One Hybrid A* leg (or its cached result); raises LegFailedError. ``pos_tol`` > 0 makes the
    goal a disc of that radius (with the heading window ``tol``). ``exhaustive`` False: a search
    whose forward and bounded reversed searches stall fails (reason ``stalled``)."""
    start, goal = pose3(start), pose3(goal)  # Python floats: the leg key, set lookups and the search take them
    if same_pose(start, goal):
        geometry = PartGeometry(start)
        return Path(np.array([[start[0], start[1], start[2], 1.0]]), [PathPart("hybrid_astar", 0, 1, label, geometry)])
    inp, log = ctx.inputs, ctx.log
    plant = inp.plant
    fixed_poses = plant.fixed_poses
    start_fixed, goal_fixed = start in fixed_poses, goal in fixed_poses
    if inp.use_prepared and tol == 0.0 and pos_tol == 0.0 and start_fixed and goal_fixed:
        prepared = prepared_leg(ctx, start, goal, label, index)
        if prepared is not None:
            return prepared
    digest, leg_cache = inp.digest, inp.leg_cache
    key = LegKey(plant.version, inp.profile.name, start, goal, float(tol), digest, float(pos_tol))
    t0 = time.perf_counter()
    result = ctx.memo.get(key)
    if result is None and leg_cache is not None:
        result = leg_cache.get(key)
    cached = result is not None
    if result is None and past(inp.deadline):  # no heuristic field for a request already late
        result = SearchResult(PlanStatus.TIMEOUT, None, 0, 0.0, LATE)
    if result is None:
        # With request obstacles the planner computes the field on its own (obstacle-aware)
        # lattice: a leg the obstacles cut off is then proven unreachable at once instead of
        # exhausting its time limit, and the search is guided around the obstacles.
        prof = inp.profile
        t_field = time.perf_counter()
        heuristic = prof.obstacle_field(digest, inp.planner, goal) if digest else prof.field(goal)
        log.field_time += time.perf_counter() - t_field
        result = inp.planner.plan(
            start,
            goal,
            goal_heading_tolerance=tol,
            goal_position_tolerance=pos_tol,
            deadline=inp.deadline,
            heuristic=heuristic,
            workspace=prof.workspace(),
            checked_ends=inp.ends_checked(start, goal, start_fixed, goal_fixed),
            tight_goals=log.tight_goals,
            fields=(lambda pose: prof.obstacle_field(digest, inp.planner, pose)) if digest else prof.field,
            exhaustive=exhaustive,
        )
        if result.ok and leg_cache is not None:
            leg_cache.put(key, result)
    if result.ok:
        ctx.memo[key] = result
    log.record_leg(label, time.perf_counter() - t0, 0 if cached else result.expansions, result.status, cached)
    if not result.ok or result.path is None:
        raise LegFailedError(label, result, index)
    if inp.planner.checker is inp.checker:
        log.swept_labels.add(label)  # the search swept its path with this checker (the leg key holds the digest)
    poses = result.path.poses.copy()
    return Path(poses, [PathPart("hybrid_astar", 0, len(poses), label, geometry_of_leg(inp, poses, result=result))])


def prepared_leg(ctx: Context, start: Pose, goal: Pose, label: str, index: int) -> Path | None:
    """The prepared leg ``start`` -> ``goal`` (searched now without request obstacles and kept,
    when it is not prepared yet). None when the request's obstacles touch its swept footprint
    (continuous check), or the obstacle-free search found nothing (or a leg its own checker
    rejects): then the leg is searched as any other. Raises LegFailedError when the search timed
    out, or failed on a request without obstacles."""
    inp, log = ctx.inputs, ctx.log
    prof = inp.profile
    key = (start, goal)  # float triples (``run_leg``)
    t0 = time.perf_counter()
    leg = prof.legs.get(key)
    hit = leg is not None
    if leg is None:
        if past(inp.deadline):  # no heuristic field for a request already late
            result = SearchResult(PlanStatus.TIMEOUT, None, 0, 0.0, LATE)
        else:
            result = prof.planner.plan(
                start, goal, deadline=inp.deadline, heuristic=prof.field(goal), workspace=prof.workspace()
            )
        found = result.ok and result.path is not None
        if found and not len(prof.checker.path_collisions(result.path.poses)):
            poses = np.ascontiguousarray(result.path.poses, dtype=np.float64)
            geometry = geometry_of_leg(inp, poses, prof.planner, result)
            leg = PreparedLeg(poses, geometry, result.expansions, result.time_s * 1000)
            prof.legs.put(key, leg)
        elif not found and (result.status is PlanStatus.TIMEOUT or not inp.digest):
            log.record_leg(label, time.perf_counter() - t0, result.expansions, result.status)
            raise LegFailedError(label, result, index)
        else:
            return None
    if inp.digest and not inp.checker.path_free(leg.poses):
        note = f"request obstacles touch the prepared leg {label!r}; searched afresh"
        if note not in log.notes:
            log.notes.append(note)
        return None
    log.record_leg(label, time.perf_counter() - t0, 0 if hit else leg.expansions, PlanStatus.OK, hit, True)
    log.swept_labels.add(label)
    poses = leg.poses.copy()
    return Path(poses, [PathPart("hybrid_astar", 0, len(poses), label, leg.geometry)])


def geometry_of_leg(inp: RouteInputs, poses: np.ndarray, planner: HybridAStar | None = None,
                    result: SearchResult | None = None) -> PartGeometry:
    """The primitive sequence of a leg: what its search drove (``SearchResult.motions``), else
    recovered from its poses and the planner's primitive set."""
    if result is not None and result.motions is not None:
        x, y, th = poses[0, :3].tolist()  # Python floats: the values of float(poses[0, k])
        return PartGeometry((x, y, th), *result.motions)
    lat = (planner or inp.planner).lattice
    radius = inp.profile.vehicle.min_turning_radius
    return leg_geometry(poses, radius, lat.prim_len, lat.prim_dth * radius, inp.planner.params.path_spacing)


def leg_or_fail(ctx: Context, start: Pose, goal: Pose, tol: float, label: str, index: int, corridor: str | None,
                pos_tol: float = 0.0, exhaustive: bool = True) -> Path:
    """``run_leg``; a failure names the corridor next to the leg: ``corridor``, else the one a
    ``<corridor>>attachment`` leg leaves."""
    try:
        return run_leg(ctx, start, goal, tol, label, index, pos_tol, exhaustive)
    except LegFailedError as fail:
        if corridor is not None:
            fail.corridor = corridor
        else:
            left = label.split(">")[0]
            if "attachment" in label and left in {k[0] for k in ctx.inputs.plant.chains}:
                fail.corridor = left
        raise
