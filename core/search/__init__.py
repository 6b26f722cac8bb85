"""Hybrid A* (Dolgov et al.) for car-like vehicles that drive forward and in reverse, as a
package by concept (after Nav2 Smac's layout):

- ``params``: SearchParams (each field's range, kernel field and doc in ``PARAMETERS``),
  PlanStatus, SearchResult and the kernel's KernelParams tuple;
- ``kernel``: the search loop (pop, goal test, analytic shot, expand, cost, push);
- ``nodes``: the node arrays; ``costs``: primitive, proximity and Reeds-Shepp costs;
- ``heuristics``: the search heuristic; ``analytic``: the analytic Reeds-Shepp expansion;
- ``trace``: sampling the found path; ``planner``: the HybridAStar facade (and its fallbacks
  when a search stalls); ``runs``: one kernel run (forward, or reversed from the goal) and why it
  stopped;
- ``cutoff``: deadlines imposed from outside (``cut_searches``, ``release_cut``).

States are continuous poses kept one per (x, y, heading-bin) cell of a lattice; motion
primitives are a straight and two arcs at the minimum turning radius, forward and (when
allowed) reverse. Every primitive and analytic expansion is tested with
:func:`corridor.core.collision.motion_free` (no footprint point moves more than the test spacing
between exact tests), and the time limit is a deadline checked inside the search.
"""

from .cutoff import cut_searches, release_cut
from .params import PARAMETERS, KernelParams, Parameter, PlanStatus, SearchParams, SearchResult
from .planner import HybridAStar, SearchWorkspace

__all__ = [
    "PARAMETERS", "HybridAStar", "KernelParams", "Parameter", "PlanStatus", "SearchParams", "SearchResult",
    "SearchWorkspace", "cut_searches", "release_cut",
]
