"""What ``corridor validate`` reports: load a plant file without raising for plant problems
and collect every error and warning with a summary of what was built."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path as FsPath

from ..errors import CorridorError, PlantError
from .load import load_plant


@dataclass
class ValidationReport:
    """What ``corridor validate`` prints."""

    path: str
    errors: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    summary: dict = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return not self.errors


def validate_plant_file(path: str | FsPath) -> ValidationReport:
    """Load and validate a plant file, collecting every error and warning (never raises for
    plant problems; a missing file is an error in the report)."""
    report = ValidationReport(str(path))
    try:
        plant = load_plant(path, validate=False)
    except PlantError as exc:
        report.errors += exc.problems
        return report
    except CorridorError as exc:
        report.errors.append(str(exc))
        return report
    report.errors += plant.problems
    report.warnings += plant.warnings
    report.summary = {
        "zones": len(plant.zones),
        "connections": plant.topology.number_of_edges(),
        "nodes": len(plant.nodes),
        "segments": len(plant.segments),
        "corridor_chains": len(plant.chains),
        "stations": len(plant.stations),
        "vehicles": sorted(plant.profiles),
    }
    return report
