"""``plan_route``: the one entry of the planners. It resolves the request, plans it with
``hybrid_astar`` (one leg) or a zoned planner (``zoned.plan_zoned``), assembles and validates the
path, and builds the ``RouteResult`` once, from what the plan accumulated."""

from __future__ import annotations

import time

from ..errors import CorridorError, InputError, NoPathError, PlanTimeoutError
from ..path import Path, concat_paths
from ..plant import Plant
from ..request import Algorithm, RouteRequest
from ..search import PlanStatus
from .context import Context, PlanLog, RouteInputs, past
from .endpoints import resolve_endpoint
from .legs import LegFailedError, run_leg
from .poses import pose3
from .results import LegCache, Plan, RouteResult
from .validation import heading_limit, piece_joint_problems, step_limit, validate_assembly
from .zoned import plan_zoned


def plan_route(
    plant: Plant, request: RouteRequest, *, leg_cache: LegCache | None = None, prepared_legs: bool = True,
    route_rank: int = 0,
) -> RouteResult:
    """Plan ``request`` (see ``corridor.core.request``) on ``plant``.

    ``roadmap`` and ``waypoint`` take their legs between fixed roadmap poses from the profile's
    prepared legs (preparing a missing one on the spot) unless ``prepared_legs`` is False;
    ``hybrid_astar`` always searches. Bad input (unknown station or vehicle, a pose outside the
    map or in collision, roadmap on a plant without zones) raises a CorridorError; planning
    failures return a RouteResult whose ``error`` names the failed leg."""
    t_start = time.perf_counter()
    algorithm = request.algorithm
    log = PlanLog()
    phases = log.phases
    prof = plant.profile(request.vehicle)
    obstacles = request.obstacles
    digest = obstacles.digest
    if past(request.deadline):
        return _deadline_passed(algorithm, prof.name, "before planning", t_start)
    t_obstacles = time.perf_counter()
    checker, planner = prof.with_obstacles(digest, obstacles.circles, obstacles.polygons)
    if digest:
        phases["obstacles"] = (time.perf_counter() - t_obstacles) * 1000.0
    if digest and past(request.deadline):
        return _deadline_passed(algorithm, prof.name, "while the obstacle set was built", t_start)
    s = resolve_endpoint(plant, request.start, "start")
    g = resolve_endpoint(plant, request.goal, "goal")
    for role, ep in (("start", s), ("goal", g)):
        if digest or ep.station is None or not plant.validated or plant.problems:
            checker.check_pose(role, ep.pose)  # a station's pose was checked when the plant was validated
    inputs = RouteInputs(
        plant, prof, checker, planner, digest, request.deadline, leg_cache,
        use_prepared=prepared_legs and algorithm is not Algorithm.HYBRID_ASTAR and prof.legs.enabled,
        checked=frozenset((pose3(s.pose), pose3(g.pose))),
        fixed_free=not digest and plant.validated and not plant.problems,
    )
    if algorithm is not Algorithm.HYBRID_ASTAR and not plant.has_zones:
        raise InputError(
            "algorithm",
            algorithm.value,
            "needs a plant with zones and corridor segments; this plant is a bare map: "
            "use --algorithm hybrid_astar (or give a plant file)",
        )
    phases["resolve"] = (time.perf_counter() - t_start) * 1000.0
    ctx = Context(inputs, log, {})

    try:
        if algorithm is Algorithm.HYBRID_ASTAR:
            plan = Plan([run_leg(ctx, s.pose, g.pose, 0.0, "start>goal", 0)])
        else:
            plan = plan_zoned(ctx, s, g, algorithm, route_rank)
    except LegFailedError as fail:
        return _result(ctx, algorithm, t_start, *_leg_failure(fail))
    except NoPathError as exc:
        return _result(ctx, algorithm, t_start, PlanStatus.NO_PATH, exc)
    pieces = plan.pieces
    t0 = time.perf_counter()
    problems = piece_joint_problems(pieces)
    path = concat_paths(pieces)
    phases["assemble"] = (time.perf_counter() - t0) * 1000.0
    t0 = time.perf_counter()
    step = step_limit(prof)
    problems += validate_assembly(plant, path, checker, step, heading_limit(prof, step), bool(digest),
                                  log.swept_labels, pieces, prof.name)
    phases["validate"] = (time.perf_counter() - t0) * 1000.0
    if problems:
        why = "the assembled path failed validation: " + "; ".join(problems)
        return _result(ctx, algorithm, t_start, PlanStatus.NO_PATH, NoPathError("path", algorithm.value, why), plan)
    return _result(ctx, algorithm, t_start, PlanStatus.OK, None, plan, path)


def _result(ctx: Context, algorithm: Algorithm, t_start: float, status: PlanStatus, error: CorridorError | None,
            plan: Plan | None = None, path: Path | None = None) -> RouteResult:
    """The RouteResult, built once: what planning accumulated (``ctx.log``, its phases completed)
    and the plan, when planning got that far (else the zone route last tried)."""
    log, inp = ctx.log, ctx.inputs
    log.search_phases()
    phases = log.phases
    phases["total"] = (time.perf_counter() - t_start) * 1000.0
    vehicle = inp.profile.name
    if plan is None:
        return RouteResult(status, path, error, algorithm, vehicle, phases, log.legs, log.tried_route,
                           checker=inp.checker, notes=log.notes)
    return RouteResult(status, path, error, algorithm, vehicle, phases, log.legs, list(plan.route),
                       list(plan.waypoints), inp.checker, log.notes, plan.alternative)


def _leg_failure(fail: LegFailedError) -> tuple[PlanStatus, CorridorError]:
    """The status and error of a plan whose leg ``fail`` failed."""
    res = fail.result
    status = res.status
    if status is PlanStatus.TIMEOUT:
        why = f"Hybrid A* leg {fail.label!r} timed out: {res.message}"
        return PlanStatus.TIMEOUT, PlanTimeoutError("leg", fail.label, why)
    why = res.message or status.value
    return PlanStatus.NO_PATH, NoPathError("leg", fail.label, f"Hybrid A* leg {fail.label!r} failed ({status}): {why}")


def _deadline_passed(algorithm: Algorithm, vehicle: str, when: str, t_start: float) -> RouteResult:
    """A TIMEOUT result without planning: the request's deadline passed ``when``."""
    error = PlanTimeoutError("timeout", "expired", f"the request's deadline passed {when}")
    phases = {"total": (time.perf_counter() - t_start) * 1000.0}
    return RouteResult(PlanStatus.TIMEOUT, None, error, algorithm, vehicle, phases)
