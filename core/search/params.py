"""What a search takes and returns: the user-facing parameters, the statuses and result, and the
kernel's own parameter tuple (numba passes a NamedTuple by value; fields are read by name)."""

from __future__ import annotations

from dataclasses import dataclass, field, fields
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


#: SearchParams.stall_expansions' default (docs/parameters.md, Stalled searches)
STALL_EXPANSIONS = 4000
_SAME = "same"  # ``_param``'s kernel default: the KernelParams field of the parameter's own name
_ROW = "parameter"  # the dataclass field metadata key of a parameter's declaration


def _param(default: float | int | bool, doc: str, *, ge: float | None = None, gt: float | None = None,
           le: float | None = None, kernel: str | None = _SAME):
    """A SearchParams field: its default, range (>= ``ge``, > ``gt``, <= ``le``), the KernelParams
    field it fills (its own name unless given; None: the facade uses it) and a one-line doc."""
    return field(default=default, metadata={_ROW: (doc, ge, gt, le, kernel)})


@dataclass(frozen=True)
class SearchParams:
    """Hybrid A* parameters; names follow Nav2 Smac where it has them (see docs/parameters.md).
    Each field declares its default, range, kernel field and doc once (the rows of ``PARAMETERS``)."""

    angle_quantization_bins: int = _param(72, "heading bins of the search lattice", ge=8, kernel=None)
    reverse_penalty: float = _param(2.0, "multiplies the cost of reverse motion", ge=1.0)
    change_penalty: float = _param(0.3, "added to the turning multiplier when the steering changes", ge=0.0)
    non_straight_penalty: float = _param(1.2, "multiplies the cost of turning motion", ge=1.0)
    cusp_penalty: float = _param(3.0, "m added once per gear change", ge=0.0)
    analytic_expansion_ratio: float = _param(3.5, "how often a Reeds-Shepp shot is tried", gt=0.0,
                                             kernel="analytic_ratio")
    analytic_expansion_max_length: float = _param(15.0, "m: longest Reeds-Shepp shot accepted", ge=0.0,
                                                  kernel="analytic_max_length")
    analytic_candidates: int = _param(4, "cheapest Reeds-Shepp words tested per shot", ge=1)
    max_iterations: int = _param(1_000_000, "expansion budget", ge=1)
    max_planning_time: float = _param(5.0, "s: hard deadline of a search", gt=0.0, kernel=None)
    tolerance: float = _param(0.0, "m: an approximate result within this of the goal", ge=0.0)
    lattice_resolution: float = _param(0.1, "m: cell of the search lattice", gt=0.0, kernel=None)
    lookup_table_size: float = _param(0.0, "m: the Reeds-Shepp length enters the heuristic within it", ge=0.0)
    path_spacing: float = _param(0.05, "m: spacing of the returned poses", gt=0.0, kernel=None)
    allow_reverse: bool = _param(True, "reverse primitives and shots")
    heuristic_weight: float = _param(2.0, "weighted A*: multiplies the heuristic", ge=1.0)
    cost_penalty: float = _param(2.0, "step cost times 1 + cost_penalty * proximity", ge=0.0)
    inflation_radius: float = _param(0.6, "m: clearance below which cost_penalty applies", ge=0.0)
    gear_heuristic: float = _param(0.5, "share of reverse_penalty - 1 where the goal lies behind", ge=0.0, le=1.0)
    stall_expansions: int = _param(STALL_EXPANSIONS, "expansions without heuristic progress before a search falls back "
                                   "(0: never)", ge=0)

    def validated(self) -> SearchParams:
        """Return self after checking every value (in field order), raising InputError naming the field."""
        for row in PARAMETERS:
            value = getattr(self, row.name)
            problem = row.problem(require_finite(row.name, value) if row.kind is float else value)
            if problem is not None:
                raise InputError(row.name, value, problem)
        return self

    def kernel_fields(self) -> dict[str, float | int | bool]:
        """The KernelParams fields these parameters fill, converted to the kernel's types."""
        return {row.kernel: row.kind(getattr(self, row.name)) for row in _KERNEL_ROWS}


class Parameter(NamedTuple):
    """A row of the parameter table: a SearchParams field (Nav2's name where Nav2 has one), the
    KernelParams field it fills (None: the facade uses it), its type, default, range and doc."""

    name: str
    kernel: str | None
    kind: type  # int, float or bool: also the conversion for the kernel
    default: float | int | bool
    ge: float | None  # value >= ge
    gt: float | None  # value > gt
    le: float | None  # value <= le
    doc: str

    def problem(self, value) -> str | None:
        """Why ``value`` (a float already through ``require_finite``) is out of range, or None."""
        if self.kind is bool:
            return None
        number = int(value) if self.kind is int else value
        if self.ge is not None and number < self.ge:
            return f"must be >= {self.ge:g}"
        if self.gt is not None and not number > self.gt:
            return f"must be > {self.gt:g}"
        if self.le is not None and number > self.le:
            return f"must be between {self.ge:g} and {self.le:g}"
        return None


def _row(f) -> Parameter:
    doc, ge, gt, le, kernel = f.metadata[_ROW]
    return Parameter(f.name, f.name if kernel == _SAME else kernel, type(f.default), f.default, ge, gt, le, doc)


#: The parameter table: one row per SearchParams field, in declaration order.
PARAMETERS: tuple[Parameter, ...] = tuple(_row(f) for f in fields(SearchParams))
_KERNEL_ROWS = tuple(row for row in PARAMETERS if row.kernel is not None)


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
    # why a search found no path (``corridor.core.errors.NO_PATH_REASONS``), None when it did
    reason: str | None = None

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
    stall_expansions: int  # > 0: end with S_STALLED after this many expansions without heuristic progress
    time_sign: float  # 1.0; -1.0: a reversed search (real goal -> real start), motions priced in the gear driven


# Kernel outcome codes
S_ANALYTIC, S_REGION, S_EXHAUSTED, S_TIMEOUT, S_ITERATIONS, S_APPROX, S_STALLED = 0, 1, 2, 3, 4, 5, 6
