"""Compatibility name for the search: everything lives in :mod:`corridor.core.search`."""

from .search import HybridAStar, PlanStatus, SearchParams, SearchResult, SearchWorkspace

__all__ = ["HybridAStar", "PlanStatus", "SearchParams", "SearchResult", "SearchWorkspace"]
