"""The plant: model, vehicle profiles, roadmap construction, zone routing, loading and validation.

Modules (imports only go down this list's arrows, no cycle):

- ``lanes``: joining segment poses, shortest lane path through consecutive corridors (no plant import).
- ``routing``: Dijkstra over the route graph and its edge weight (no plant import).
- ``profiles``: VehicleProfile with its bounded caches, CacheLimits, build_profile.
- ``model``: Segment, CorridorChain, Station, Plant  (-> profiles, lanes, routing).
- ``build``: roadmap construction at load time  (-> lanes, model, routing).
- ``validation``: structure and geometry checks  (-> model).
- ``load``: files, pydantic model, version hash, load_plant, plant_from_map  (-> model, profiles, build, validation).
- ``report``: validate_plant_file for ``corridor validate``  (-> load).
"""

from .load import (
    default_plant_path,
    file_version,
    is_bare_map,
    load_plant,
    parse_plant_model,
    plant_from_map,
    read_plant_document,
    shipped_plant_path,
)
from .model import CorridorChain, Plant, Pose, Segment, Station, canonical_id
from .profiles import CacheLimits, VehicleProfile, build_profile
from .report import ValidationReport, validate_plant_file
from .routing import EndHeading, zone_route
from .validation import geometry_problems, structure_problems

__all__ = [
    "CacheLimits",
    "CorridorChain",
    "Plant",
    "Pose",
    "Segment",
    "Station",
    "ValidationReport",
    "VehicleProfile",
    "build_profile",
    "canonical_id",
    "default_plant_path",
    "file_version",
    "geometry_problems",
    "is_bare_map",
    "load_plant",
    "parse_plant_model",
    "plant_from_map",
    "read_plant_document",
    "shipped_plant_path",
    "structure_problems",
    "validate_plant_file",
    "EndHeading",
    "zone_route",
]
