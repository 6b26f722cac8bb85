"""The default plant with the stall fallback turned off (``search: {stall_expansions: 0}``), for
tests that need a search that runs for seconds: with the fallback (docs/planners.md, *Stalled
searches*) the slow queries these tests were picked for end in well under a second."""

from __future__ import annotations

from pathlib import Path

from corridor.core.plant import default_plant_path

_VEHICLE_LINE = "  min_turning_radius: 1.6\n"


def slow_search_plant_file(folder: Path) -> Path:
    """Write the default plant, its vehicle's searches without the stall fallback, into ``folder``."""
    source = Path(default_plant_path())
    text = source.read_text()
    assert text.count(_VEHICLE_LINE) == 1, "the default plant's vehicle block changed: update this helper"
    text = text.replace(_VEHICLE_LINE, _VEHICLE_LINE + "  search: {stall_expansions: 0}\n")
    text = text.replace("map: default_map.yaml", f"map: {source.parent / 'default_map.yaml'}")
    target = folder / "slow_search_plant.yaml"
    target.write_text(text)
    return target
