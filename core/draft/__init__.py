"""Drafting a plant from an occupancy grid (``corridor plant draft``): see docs/draft.md."""

from .draft import DraftResult, draft_plant
from .stations import StationSpec

__all__ = ["DraftResult", "StationSpec", "draft_plant"]
