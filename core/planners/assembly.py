"""Assembling a roadmap plan from corridor slices: the steps (``PieceStep``: a fixed run of lane
slices; ``LegStep``: a Hybrid A* leg between them), built without the request, and running them
for a request (legs searched in driving order)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from ..path import Path
from ..plant import Plant
from ..request import Pose
from .context import Context
from .fixed import Slice, lane_run
from .legs import leg_or_fail
from .poses import same_pose


@dataclass(frozen=True, slots=True)
class PieceStep:
    """A fixed piece: consecutive lane slices that meet end to start (``fixed.lane_run``)."""

    piece: Path


@dataclass(frozen=True, slots=True)
class LegStep:
    """A Hybrid A* leg ``start`` -> ``goal`` (None: the detachment, or the attachment pose) next to
    ``corridor`` (for re-routing), between the slices ``before`` and ``after`` (indices, None at
    the ends)."""

    start: Pose | None
    goal: Pose | None
    label: str
    corridor: str | None
    before: int | None
    after: int | None


Step = PieceStep | LegStep


#: The legs of an assembled plan: each one's piece index and its step.
PlacedLegs = list[tuple[int, LegStep]]


def assemble(ctx: Context, detach: Pose, slices: list[Slice], attach: Pose) -> tuple[list[Path], PlacedLegs]:
    """Legs and fixed corridor parts for ``slices`` (empty slices skipped), and where each leg is."""
    return run_steps(ctx, detach, assembly_steps(ctx.inputs.plant, slices), attach)


def assembly_steps(plant: Plant, slices: Sequence[Slice]) -> tuple[Step, ...]:
    """What ``assemble`` does for ``slices``, without the request: a ``PieceStep`` for each run of
    lane slices that meet end to start, a ``LegStep`` for each Hybrid A* leg."""
    steps: list[Step] = []
    cursor, name, before = None, "detachment", None  # cursor None: the detachment pose
    skipped: list[str] = []
    run: list[Slice] = []  # consecutive lane slices meeting end to start, added as one piece
    for i, sl in enumerate(slices):
        if sl.empty:
            skipped.append(sl.chain.label)
            continue
        start = sl.start_pose
        # (a corridor part ending where the next one starts needs no leg: the one-pose leg would
        # add no pose, part, record or cusp to the plan; the first slice always has one)
        if cursor is None or not (cursor == start or same_pose(cursor, start)):
            if run:
                steps.append(PieceStep(lane_run(plant, run)))
                run = []
            target = sl.chain.corridor if sl.k0 == 0 else f"{sl.chain.corridor} node {sl.nodes[sl.k0]}"
            label = f"{name}>{target}" + instead_of(skipped)
            steps.append(LegStep(cursor, start, label, sl.chain.corridor, before, i))
        run.append(sl)
        cursor, before, skipped = sl.end_pose, i, []
        name = sl.chain.corridor if sl.k1 == len(sl.chain.segments) else f"{sl.chain.corridor} node {sl.nodes[sl.k1]}"
    if run:
        steps.append(PieceStep(lane_run(plant, run)))
    steps.append(LegStep(cursor, None, f"{name}>attachment" + instead_of(skipped), None, before, None))
    return tuple(steps)


def run_steps(ctx: Context, detach: Pose, steps: Sequence[Step], attach: Pose) -> tuple[list[Path], PlacedLegs]:
    """The pieces of ``assembly_steps``' steps (legs searched in driving order) and where each leg is."""
    pieces: list[Path] = []
    legs: PlacedLegs = []
    for step in steps:
        if isinstance(step, PieceStep):
            pieces.append(step.piece)
            continue
        legs.append((len(pieces), step))
        start = detach if step.start is None else step.start
        goal = attach if step.goal is None else step.goal
        # (a leg to a free attachment pose that stalls gives way to Hybrid A*'s own plan: zoned.plan_zoned)
        exhaustive = step.goal is not None or not ctx.free_goal_gives_way or ctx.inputs.plant.is_fixed_pose(attach)
        pieces.append(leg_or_fail(ctx, start, goal, 0.0, step.label, len(legs) - 1, step.corridor, 0.0, exhaustive))
    return pieces, legs


def instead_of(skipped: list[str]) -> str:
    """The label suffix of a leg driven instead of the lanes ``skipped``."""
    return f" (free, instead of lane {', '.join(skipped)})" if skipped else ""
