"""Roadmap's fewest-manoeuvres search (docs/planners.md, Fewest manoeuvres, steps 1 and 3): when a
Hybrid A* leg between fixed pieces needs cusps, free stretches instead of the first or last
segments of the lane next to it (or of the whole lane), then one free stretch instead of all lanes."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from ..request import Pose
from .assembly import PlacedLegs, Step, assemble, run_steps
from .context import Context
from .fewest import IMPROVEMENT_ROUNDS, Candidate, Ends, better, forced_cusps, leg_cusps, plan_cost
from .fixed import Slice
from .free_ends import free_pose
from .legs import LegFailedError, run_leg
from .results import PLANNED, Plan

FREE_NO_LANES = "free Hybrid A* from the detachment to the attachment pose, no lanes"


@dataclass(slots=True)
class LaneCandidate(Candidate):
    """A roadmap plan of some slices of the route's lanes, ``alternative`` saying what changed."""

    slices: list[Slice]
    alternative: str


def lanes_if_cheaper(ctx: Context, detach: Pose, slices: list[Slice], attach: Pose, ends: Ends,
                     steps: Sequence[Step]) -> Plan:
    """The planned pieces (of ``slices``' assembly ``steps``), or, when a Hybrid A* leg between
    fixed pieces needs cusps, the cheapest of the alternatives (cost = length + a cusp price per
    cusp, ``fewest.cusp_price``): a free Hybrid A* stretch instead of the first or last segments
    of the lane next to that leg (the leg then joins the lane at a later node, or leaves it at an
    earlier one, or skips it), and one free Hybrid A* stretch from the detachment to the
    attachment pose instead of all lanes. The alternative taken is ``Plan.alternative`` and in the
    labels of the changed parts."""
    pieces, legs = run_steps(ctx, detach, steps, attach)
    if not ctx.inputs.plant.fewest_manoeuvres:
        return Plan(pieces)
    cusps = leg_cusps(pieces, legs)
    if not any(cusps):
        return Plan(pieces)
    forced = forced_cusps(ends)
    cost, n_cusps = plan_cost(ctx, pieces, ends)
    best = LaneCandidate(cost, n_cusps, pieces, slices, PLANNED)
    free_ends = (free_pose(ctx, detach), free_pose(ctx, attach))
    for _ in range(IMPROVEMENT_ROUNDS):
        improved = False
        for cand in _trimmed_lanes(slices, legs, cusps, free_ends):
            if best.cusps <= forced:
                break  # nothing can have fewer cusps: the remaining candidates could not be taken
            try:
                cand_pieces, cand_legs = assemble(ctx, detach, cand, attach)
            except LegFailedError:
                continue
            cost, n_cusps = plan_cost(ctx, cand_pieces, ends)
            if better(cost, n_cusps, best):
                best, improved = LaneCandidate(cost, n_cusps, cand_pieces, cand, _describe(cand)), True
                legs, cusps = cand_legs, leg_cusps(cand_pieces, cand_legs)
        slices = best.slices
        if not improved or not any(cusps):
            break
    if any(cusps) and slices and best.cusps > forced and not any(free_ends):
        # (with a free end, free_ends.hybrid_astar_if_fewer_cusps is this request's free stretch)
        try:
            free = [run_leg(ctx, detach, attach, 0.0, "detachment>attachment (free, no lanes)", 0)]
        except LegFailedError:
            free = None
        if free is not None:
            cost, n_cusps = plan_cost(ctx, free, ends)
            if better(cost, n_cusps, best):
                best = LaneCandidate(cost, n_cusps, free, [], FREE_NO_LANES)
    if best.alternative != PLANNED:
        ctx.log.notes.append(f"fewest manoeuvres: {best.alternative} ({best.cusps} cusps, cost {best.cost:.1f} m)")
    return Plan(best.pieces, best.alternative)


def _trimmed_lanes(slices: list[Slice], legs: PlacedLegs, cusps: list[int],
                   free_ends: tuple[bool, bool] = (False, False)) -> list[list[Slice]]:
    """The slices with the lane after (or before) each leg that needs cusps joined later (left
    earlier) by one or two segments, or skipped. Not where that would re-plan a leg from a free
    detachment pose or to a free attachment pose (``free_ends``): each would be a fresh search."""
    out = []
    for (_, step), n in zip(legs, cusps, strict=True):
        if not n:
            continue
        if step.after is not None and not (free_ends[0] and step.start is None):
            sl = slices[step.after]
            heads = sorted({k for k in (sl.k0 + 1, sl.k0 + 2, sl.k1) if sl.k0 < k <= sl.k1})  # 1, 2 or all dropped
            out += [_replace(slices, step.after, sl.trimmed(k, sl.k1)) for k in heads]
        if step.before is not None and not (free_ends[1] and step.goal is None):
            sl = slices[step.before]
            tails = sorted({k for k in (sl.k1 - 1, sl.k1 - 2, sl.k0) if sl.k0 <= k < sl.k1}, reverse=True)
            out += [_replace(slices, step.before, sl.trimmed(sl.k0, k)) for k in tails]
    return out


def _replace(slices: list[Slice], i: int, sl: Slice) -> list[Slice]:
    out = list(slices)
    out[i] = sl
    return out


def _describe(slices: list[Slice]) -> str:
    parts = []
    for sl in slices:
        if sl.full:
            continue
        if sl.empty:
            parts.append(f"free Hybrid A* instead of lane {sl.chain.label}")
        else:
            parts.append(f"lane {sl.chain.label} only between nodes {sl.nodes[sl.k0]} and {sl.nodes[sl.k1]}")
    return "; ".join(parts) or PLANNED
