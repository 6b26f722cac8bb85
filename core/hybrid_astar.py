"""Compatibility name for the search: everything lives in :mod:`corridor.core.search`; the motion
validator it uses (formerly a copy here) is :func:`corridor.core.collision.motion_free`."""

from .collision import motion_free
from .search import HybridAStar, PlanStatus, SearchParams, SearchResult, SearchWorkspace
from .search.cutoff import cut_searches, release_cut

__all__ = [
    "HybridAStar", "PlanStatus", "SearchParams", "SearchResult", "SearchWorkspace", "cut_searches", "motion_free",
    "release_cut",
]
