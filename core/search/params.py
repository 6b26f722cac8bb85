"""What a search takes and returns: the user-facing parameters, the statuses and result, and the
kernel's own parameter tuple (numba passes a NamedTuple by value; fields are read by name)."""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum
from typing import NamedTuple

from ..errors import CorridorError, InputError, require_finite
from ..path import Path


class PlanStatus(StrEnum):
    """Outcome of a search (OMPL-like vocabulary). APPROXIMATE: a path to the closest pose
    found within ``tolerance`` of a goal that was not reached."""

    OK = "ok"
    APPROXIMATE = "approximate"
    NO_PATH = "no_path"
    TIMEOUT = "timeout"
    INVALID_START = "invalid_start"
    INVALID_GOAL = "invalid_goal"


@dataclass(frozen=True)
class SearchParams:
    """Hybrid A* parameters; names follow Nav2 Smac where it has them (see docs/parameters.md)."""

    angle_quantization_bins: int = 72
    reverse_penalty: float = 2.0
    change_penalty: float = 0.3
    non_straight_penalty: float = 1.2
    cusp_penalty: float = 3.0
    analytic_expansion_ratio: float = 3.5
    analytic_expansion_max_length: float = 15.0
    analytic_candidates: int = 4
    max_iterations: int = 1_000_000
    max_planning_time: float = 5.0
    tolerance: float = 0.0
    lattice_resolution: float = 0.1
    lookup_table_size: float = 0.0
    path_spacing: float = 0.05
    allow_reverse: bool = True
    heuristic_weight: float = 2.0
    cost_penalty: float = 2.0
    inflation_radius: float = 0.6
    gear_heuristic: float = 0.5

    def validated(self) -> SearchParams:
        """Return self after checking every value, raising InputError naming the field."""
        if int(self.angle_quantization_bins) < 8:
            raise InputError("angle_quantization_bins", self.angle_quantization_bins, "must be >= 8")
        for name in ("reverse_penalty", "non_straight_penalty", "heuristic_weight"):
            if require_finite(name, getattr(self, name)) < 1.0:
                raise InputError(name, getattr(self, name), "must be >= 1")
        for name in ("change_penalty", "cusp_penalty", "tolerance", "analytic_expansion_max_length",
                     "lookup_table_size", "cost_penalty", "inflation_radius", "gear_heuristic"):
            if require_finite(name, getattr(self, name)) < 0.0:
                raise InputError(name, getattr(self, name), "must be >= 0")
        for name in ("analytic_expansion_ratio", "max_planning_time", "lattice_resolution", "path_spacing"):
            if not require_finite(name, getattr(self, name)) > 0.0:
                raise InputError(name, getattr(self, name), "must be > 0")
        if self.gear_heuristic > 1.0:
            raise InputError("gear_heuristic", self.gear_heuristic, "must be between 0 and 1")
        if int(self.max_iterations) < 1:
            raise InputError("max_iterations", self.max_iterations, "must be >= 1")
        if int(self.analytic_candidates) < 1:
            raise InputError("analytic_candidates", self.analytic_candidates, "must be >= 1")
        return self


@dataclass
class SearchResult:
    """A search outcome: status, path (world frame) when ok or approximate, statistics and a message."""

    status: PlanStatus
    path: Path | None
    expansions: int
    time_s: float
    message: str = ""
    error: CorridorError | None = None
    goal_error: float = 0.0
    # what the search drove to the path's end: (motions, index of the analytic shot's first or
    # None), ``corridor.core.part_geometry.search_motions``; None when not known
    motions: tuple | None = None
    # True when the path passed the validator's continuous sweep with the planner's checker
    # (``CollisionChecker.path_collisions``), False when it did not, None when not tested
    swept_clear: bool | None = None

    @property
    def ok(self) -> bool:
        """True when a path was found (to the goal, or APPROXIMATE: to the closest pose within tolerance)."""
        return self.status in (PlanStatus.OK, PlanStatus.APPROXIMATE)


class KernelParams(NamedTuple):
    """Everything the search kernel needs besides arrays, in the grid's local frame."""

    radius: float  # minimum turning radius (m)
    prim_len: float  # straight primitive length (m)
    prim_dth: float  # heading change of an arc primitive (rad)
    reverse_penalty: float
    change_penalty: float
    non_straight_penalty: float
    cusp_penalty: float
    analytic_ratio: float
    analytic_max_length: float
    analytic_candidates: int
    max_iterations: int
    deadline: float  # absolute time.perf_counter()
    goal_position_tolerance: float  # > 0 makes the goal a region
    goal_heading_tolerance: float
    tolerance: float  # approximate result within this distance
    lookup_table_size: float  # Reeds-Shepp heuristic within this distance of the goal
    allow_reverse: bool
    lattice: float  # lattice cell (m)
    nx: int
    ny: int
    bins: int
    field_cell: float  # cell of the 2D heuristic field (m)
    inscribed_x: float  # inscribed-circle centre in the vehicle frame
    inscribed_y: float
    heuristic_weight: float
    cost_penalty: float
    inflation_radius: float
    fine_radius: float  # exact-footprint retries within this cost / heuristic of start / goal
    gear_heuristic: float  # 0..1: field x (1 + (reverse_penalty - 1) x this) where the goal lies behind


# Kernel outcome codes
S_ANALYTIC, S_REGION, S_EXHAUSTED, S_TIMEOUT, S_ITERATIONS, S_APPROX = 0, 1, 2, 3, 4, 5
