"""Drafting a plant from an occupancy grid (``corridor plant draft``): see docs/draft.md."""

from .draft import DraftResult, NarrowPassage, draft_plant
from .stations import StationSpec

__all__ = ["DraftResult", "NarrowPassage", "StationSpec", "draft_plant"]
