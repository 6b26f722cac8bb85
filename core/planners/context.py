"""One request being planned: its inputs (``RouteInputs``, fixed once the request is resolved),
what planning it accumulates (``PlanLog``) and the legs it searched (``LegMemo``)."""

from __future__ import annotations

import time
from dataclasses import dataclass

from ..collision import CollisionChecker
from ..plant import Plant, VehicleProfile
from ..request import Pose
from ..search import HybridAStar, PlanStatus, SearchResult
from .results import LegCache, LegKey, LegRecord

#: The legs one request searched, by key: its alternatives reuse them.
LegMemo = dict[LegKey, SearchResult]


@dataclass(frozen=True, slots=True)
class RouteInputs:
    """What a request is planned with, fixed once it is resolved: the plant, the vehicle profile,
    the checker and planner with the request's obstacles (their ``digest``, '' without), the
    deadline and the leg cache."""

    plant: Plant
    profile: VehicleProfile
    checker: CollisionChecker
    planner: HybridAStar
    digest: str
    deadline: float | None
    leg_cache: LegCache | None
    use_prepared: bool  # take legs between fixed poses from the profile's prepared legs
    checked: frozenset[Pose]  # poses ``checker.check_pose`` passed for this request (its start and goal)
    fixed_free: bool  # the plant's fixed poses are free for ``checker`` (validated, no request obstacles)

    def ends_checked(self, start: Pose, goal: Pose, start_fixed: bool, goal_fixed: bool) -> bool:
        """True when both poses (float triples; ``*_fixed``: one of the plant's fixed poses) are
        known free for ``checker``, so a leg's search need not test them."""
        fixed_free = self.fixed_free
        return (start in self.checked or (fixed_free and start_fixed)) and (
            goal in self.checked or (fixed_free and goal_fixed))


class PlanLog:
    """What planning a request accumulates: phase times (ms), leg records, the Hybrid A* time (s)
    and the part of it spent getting heuristic fields, the labels of legs whose poses were swept
    with the request's checker already (prepared legs, and searched ones: ``HybridAStar.plan``
    sweeps every path it returns), the notes, the zone sequence last tried, and the goals that
    stalled a forward search (its other legs there search reversed first)."""

    __slots__ = ("field_time", "ha_time", "legs", "notes", "phases", "swept_labels", "tight_goals", "tried_route")

    def __init__(self) -> None:
        self.phases: dict[str, float] = {}
        self.legs: list[LegRecord] = []
        self.ha_time = 0.0
        self.field_time = 0.0
        self.swept_labels: set[str] = set()
        self.notes: list[str] = []
        self.tried_route: list[str] = []
        self.tight_goals: set = set()  # goals that stalled a forward search (``HybridAStar.plan``)

    def record_leg(self, label: str, elapsed: float, expansions: int, status: PlanStatus,
                   cached: bool = False, prepared: bool = False) -> None:
        """Count ``elapsed`` seconds of Hybrid A* and record the leg."""
        self.ha_time += elapsed
        self.legs.append(LegRecord(label, elapsed * 1000.0, expansions, status, cached, prepared))

    def search_phases(self) -> None:
        """The Hybrid A* legs' time (ms): ``hybrid_astar`` in all, ``field`` of it getting heuristic
        fields, ``search`` the rest (the searches themselves)."""
        phases = self.phases
        phases["hybrid_astar"] = self.ha_time * 1000.0
        phases["field"] = self.field_time * 1000.0
        phases["search"] = (self.ha_time - self.field_time) * 1000.0


@dataclass(frozen=True, slots=True)
class Context:
    """One request being planned: ``inputs``, ``log`` and ``memo``; ``free_goal_gives_way``: a
    leg to a free goal pose whose forward and bounded reversed searches stall fails (``legs.run_leg``'s
    ``exhaustive``), Hybrid A*'s own plan replacing the plan (``zoned.plan_zoned``)."""

    inputs: RouteInputs
    log: PlanLog
    memo: LegMemo
    free_goal_gives_way: bool = False


def past(deadline: float | None) -> bool:
    """True once ``deadline`` (a ``time.perf_counter()`` value; None: no deadline) has passed."""
    return deadline is not None and time.perf_counter() >= deadline
