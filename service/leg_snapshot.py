"""Prepared legs on disk: a plant's prepared legs (``corridor.core.leg_store``) written once and
read at the next load, so that station pairs are answered without searching (and so without
compiling the search kernel on a cold start: docs/service.md, "Cold start with prepared legs").

A snapshot is a gzip-compressed JSON document beside the plant file (``<plant>.legs.json.gz``,
``corridor.service.leg_snapshot_file``; ``corridor plant prepare`` writes it). It names the plant
version it was prepared for (the hash of the plant file, its map YAML and image: vehicles and
search parameters included) and the corridor version; a
snapshot for another version is ignored. Each leg is stored as what the search drove: its start
pose and its motions (curvature, length, gear; runs of equal motions as one entry with a count),
sampled again on reading as the search samples them. Nothing read is trusted: a leg is kept only
when its start is the key's start, it ends within the plant's join tolerances of the key's goal,
every motion's curvature is within the vehicle's limit (and reverse only when it may reverse),
and the profile's own continuous footprint check finds it collision-free, as when a searched leg
is stored.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from corridor.core.geometry import wrap_angle
from corridor.core.leg_store import LegKey, PreparedLeg
from corridor.core.part_geometry import Motion, PartGeometry
from corridor.schemas.path_sampling import sample_part

from .leg_snapshot_file import FORMAT, package_version, read_document, snapshot_path, write_document

__all__ = ["SnapshotLoad", "load_snapshot", "snapshot_document", "snapshot_path", "write_snapshot"]


@dataclass(frozen=True)
class SnapshotLoad:
    """What reading a snapshot did: legs stored per profile, legs refused (and why, the first
    few), and why nothing was read (``skipped``: no file, another plant version, ...)."""

    path: Path
    stored: dict[str, int]
    refused: int = 0
    reasons: tuple[str, ...] = ()
    skipped: str | None = None

    @property
    def legs(self) -> int:
        """Legs stored over all profiles."""
        return sum(self.stored.values())


def _run_length(motions: tuple[Motion, ...]) -> list[list[float]]:
    runs: list[list[float]] = []
    for m in motions:
        if runs and runs[-1][0] == m.curvature and runs[-1][1] == m.length and runs[-1][2] == m.gear:
            runs[-1][3] += 1
        else:
            runs.append([m.curvature, m.length, m.gear, 1])
    return runs


def snapshot_document(plant) -> dict:
    """The snapshot of every profile's prepared legs now in ``plant`` (sorted by key)."""
    profiles = {}
    for name, prof in plant.profiles.items():
        legs = []
        for (start, goal), leg in sorted(prof.legs.items()):
            geometry = leg.geometry
            if geometry is None or geometry.beziers:
                continue
            legs.append({
                "from": list(start), "to": list(goal), "start": list(geometry.start),
                "motions": _run_length(geometry.motions), "analytic_from": geometry.analytic_from,
                "expansions": leg.expansions,  # no search time: the same legs give the same bytes
            })
        profiles[name] = {"legs": legs}
    return {"format": FORMAT, "plant": plant.name, "plant_version": plant.version,
            "corridor_version": package_version(), "profiles": profiles}


def write_snapshot(plant, path: str | Path) -> int:
    """Write the snapshot of ``plant``'s prepared legs to ``path``; returns the legs written."""
    document = snapshot_document(plant)
    write_document(document, path)
    return sum(len(p["legs"]) for p in document["profiles"].values())


def _motions(runs: list) -> tuple[Motion, ...]:
    out: list[Motion] = []
    for curvature, length, gear, count in runs:
        out.extend([Motion(float(curvature), float(length), int(gear))] * int(count))
    return tuple(out)


def _pose(value: list) -> tuple[float, float, float]:
    x, y, th = (float(v) for v in value)
    return (x, y, th)


def _leg_problem(plant, prof, key: LegKey, poses: np.ndarray, geometry: PartGeometry) -> str | None:
    """Why the stored leg ``key`` cannot be used as it is (None: it can)."""
    start, goal = key
    first = geometry.start
    if len(poses) < 2 or math.hypot(first[0] - start[0], first[1] - start[1]) > 1e-9 \
            or abs(float(wrap_angle(first[2] - start[2]))) > 1e-9:
        return "its start is not the key's start"
    limit = 1.0 / prof.vehicle.min_turning_radius * (1.0 + 1e-9)
    for m in geometry.motions:
        if not (m.length > 0.0 and math.isfinite(m.curvature) and abs(m.curvature) <= limit and m.gear in (1, -1)):
            return f"a motion (curvature {m.curvature}, length {m.length}, gear {m.gear}) is not drivable"
        if m.gear < 0 and not prof.vehicle.allow_reverse:
            return "it reverses, and the vehicle may not"
    end = poses[-1]
    if math.hypot(end[0] - goal[0], end[1] - goal[1]) > plant.join_position_tolerance + 1e-9:
        return "it ends away from the key's goal"
    if abs(float(wrap_angle(end[2] - goal[2]))) > plant.join_heading_tolerance + 1e-9:
        return "it ends at another heading than the key's goal"
    if len(prof.checker.path_collisions(poses)):
        return "the footprint check finds a collision"
    return None


def load_snapshot(plant, path: str | Path) -> SnapshotLoad:
    """Store the legs of the snapshot at ``path`` in ``plant``'s profiles (each one checked as
    the module docstring says). A missing file, another format, plant version or corridor
    version reads nothing and says so in ``skipped``."""
    path = Path(path)
    try:
        document = read_document(path)
    except FileNotFoundError:
        return SnapshotLoad(path, {}, skipped="no snapshot file")
    except (OSError, EOFError, ValueError) as exc:
        return SnapshotLoad(path, {}, skipped=f"unreadable: {exc}")
    if not isinstance(document, dict) or document.get("format") != FORMAT:
        return SnapshotLoad(path, {}, skipped=f"not a {FORMAT} document")
    if document.get("plant_version") != plant.version:
        return SnapshotLoad(path, {}, skipped=f"prepared for plant version {document.get('plant_version')}, "
                                              f"not {plant.version}")
    if document.get("corridor_version") != package_version():
        return SnapshotLoad(path, {}, skipped=f"written by corridor {document.get('corridor_version')}")
    stored: dict[str, int] = {}
    refused, reasons = 0, []
    for name, entry in (document.get("profiles") or {}).items():
        prof = plant.profiles.get(name)
        if prof is None or not prof.legs.enabled:
            continue
        spacing = prof.planner.params.path_spacing
        count = 0
        for item in entry.get("legs", []):
            try:
                key = (_pose(item["from"]), _pose(item["to"]))
                analytic = item.get("analytic_from")
                geometry = PartGeometry(_pose(item["start"]), _motions(item["motions"]),
                                        None if analytic is None else int(analytic))
                poses = np.ascontiguousarray(sample_part(geometry, spacing), dtype=np.float64)
                problem = _leg_problem(plant, prof, key, poses, geometry)
            except (KeyError, TypeError, ValueError) as exc:
                problem, key = f"malformed: {exc}", None
            if problem is not None:
                refused += 1
                if len(reasons) < 3:
                    reasons.append(f"{name} leg {key}: {problem}")
                continue
            prof.legs.put(key, PreparedLeg(poses, geometry, int(item.get("expansions", 0)),
                                           0.0))
            count += 1
        stored[name] = count
    return SnapshotLoad(path, stored, refused, tuple(reasons))
