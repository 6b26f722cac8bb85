"""Loading a plant: reading the file, validating it against the pydantic model with element
paths in the messages, hashing the files into a version, building profiles and the roadmap
(``load_plant``), or a zone-less plant from a bare ROS map (``plant_from_map``)."""

from __future__ import annotations

import hashlib
import json
import time
from collections.abc import Iterable
from importlib import resources
from pathlib import Path as FsPath
from typing import Any

import yaml

from corridor.schemas.plant_file import PlantFile

from ..errors import InputError, PlantError
from ..grid_map import load_ros_map, load_yaml
from ..vehicle import Vehicle
from .build import build_roadmap
from .model import Plant
from .profiles import CacheLimits, VehicleProfile, build_profile, search_params
from .validation import geometry_problems, structure_problems

#: libyaml's safe loader when PyYAML has it (drafted plants have thousands of segments), else the pure one.
_YAML_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


def default_plant_path() -> FsPath:
    """The embedded default plant file (package data ``corridor.maps``)."""
    return FsPath(str(resources.files("corridor.maps") / "default_plant.yaml"))


def shipped_plant_path(name: str) -> FsPath:
    """A plant shipped as package data ``corridor.maps``: ``default`` or ``warehouse``."""
    return FsPath(str(resources.files("corridor.maps") / f"{name}_plant.yaml"))


def read_plant_document(path: FsPath) -> dict:
    """Parse a plant file (YAML or JSON) into a dict; InputError when unreadable."""
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError("plant", str(path), "file not found") from None
    except OSError as exc:
        raise InputError("plant", str(path), f"cannot read: {exc.strerror}") from None
    try:
        data = json.loads(text) if path.suffix.lower() == ".json" else yaml.load(text, Loader=_YAML_LOADER)
    except (yaml.YAMLError, json.JSONDecodeError) as exc:
        raise PlantError("plant", str(path), f"not valid YAML/JSON: {exc}".replace("\n", " ")) from None
    if not isinstance(data, dict):
        raise PlantError("plant", str(path), "must be a mapping at the top level")
    return data


def is_bare_map(data: dict) -> bool:
    """True for a ROS map_server YAML (has ``image``, no plant keys)."""
    return "image" in data and "zones" not in data and "vehicles" not in data


def parse_plant_model(data: dict, where: str) -> PlantFile:
    """Validate a plant document; PlantError listing every field problem."""
    import pydantic

    try:
        return PlantFile.model_validate(data)
    except pydantic.ValidationError as exc:
        problems = []
        for err in exc.errors():
            loc = _element_path(data, err["loc"])
            problems.append(f"{loc}: {err['msg']} (got {err.get('input')!r})")
        raise PlantError(
            "plant", where, f"{len(problems)} problem(s) in the plant file: {problems[0]}", problems
        ) from None


def _element_path(data: Any, loc: tuple) -> str:
    """'zones[3](id=C1).rect' style path naming the element where possible."""
    parts: list[str] = []
    node = data
    for item in loc:
        if isinstance(item, int) and isinstance(node, list):
            label = f"[{item}]"
            if 0 <= item < len(node) and isinstance(node[item], dict):
                ident = node[item].get("id", node[item].get("name"))
                if ident is not None:
                    label += f"(id={ident})"
                node = node[item]
            else:
                node = None
            parts.append(label)
        else:
            parts.append(("." if parts else "") + str(item))
            node = node.get(item) if isinstance(node, dict) else None
    return "".join(parts) or "(root)"


def file_version(paths: Iterable[FsPath]) -> str:
    """Hash of the bytes of the given files (plant file, map YAML, map image)."""
    h = hashlib.sha256()
    for p in paths:
        try:
            h.update(p.read_bytes())
        except OSError:
            h.update(str(p).encode())
    return h.hexdigest()[:16]


def load_plant(
    path: str | FsPath | None = None, *, validate: bool = True, cache_limits: CacheLimits | None = None
) -> Plant:
    """Load a plant file (default: the embedded default plant) and build everything once.

    With ``validate`` (the default) a plant with validation errors raises PlantError listing
    every problem; warnings are kept in ``plant.warnings``. ``cache_limits`` bound each
    vehicle profile's caches (default ``CacheLimits()``)."""
    limits = cache_limits or CacheLimits()
    t0 = time.perf_counter()
    plant_path = FsPath(path) if path is not None else default_plant_path()
    data = read_plant_document(plant_path)
    if is_bare_map(data):
        raise PlantError(
            "plant",
            str(plant_path),
            "is a bare ROS map YAML, not a plant file; use plant_from_map() with a footprint and turning radius",
        )
    model = parse_plant_model(data, str(plant_path))
    problems = structure_problems(model)
    if problems:
        raise PlantError("plant", str(plant_path), f"{len(problems)} problem(s): {problems[0]}", problems)
    map_path = (plant_path.parent / model.map).resolve()
    grid = load_ros_map(map_path, unknown_is_obstacle=model.unknown_is_obstacle)
    image_path = _map_image_path(map_path)
    version = file_version([plant_path, map_path] + ([image_path] if image_path else []))
    profiles = {v.name: build_profile(v, grid, limits) for v in model.vehicles}
    plant = Plant(
        name=model.name,
        path=plant_path.resolve(),
        version=version,
        grid=grid,
        profiles=profiles,
        default_vehicle=model.default_vehicle or model.vehicles[0].name,
        model=model,
        waypoint_heading_tolerance=model.planning.waypoint_heading_tolerance,
        waypoint_position_tolerance=model.planning.waypoint_position_tolerance,
        fewest_manoeuvres=model.planning.fewest_manoeuvres,
        join_position_tolerance=model.planning.join_position_tolerance,
        join_heading_tolerance=model.planning.join_heading_tolerance,
        curvature_margin=model.planning.curvature_margin,
        cache_limits=limits,
    )
    build_roadmap(plant, model)
    plant.pin_fixed_goals()
    errors, warnings = geometry_problems(plant)
    plant.problems, plant.warnings = plant.problems + errors, plant.warnings + warnings
    plant.validated = True
    if validate and plant.problems:
        raise PlantError(
            "plant", str(plant_path), f"{len(plant.problems)} problem(s): {plant.problems[0]}", plant.problems
        )
    plant.load_time_s = time.perf_counter() - t0
    return plant


def _map_image_path(map_yaml: FsPath) -> FsPath | None:
    try:
        meta = load_yaml(map_yaml.read_text(encoding="utf-8"))
        return (map_yaml.parent / str(meta["image"])).resolve()
    except Exception:  # noqa: BLE001 - the map loader reports map problems itself
        return None


def plant_from_map(
    map_yaml: str | FsPath,
    footprint,
    min_turning_radius: float,
    *,
    name: str | None = None,
    allow_reverse: bool = True,
    search: dict | None = None,
    cache_limits: CacheLimits | None = None,
) -> Plant:
    """A plant without zones from a bare ROS map and a vehicle: only ``hybrid_astar`` plans on it."""
    limits = cache_limits or CacheLimits()
    map_path = FsPath(map_yaml).resolve()
    grid = load_ros_map(map_path)
    vehicle = Vehicle(footprint, min_turning_radius, allow_reverse, 0.0, "vehicle")
    params = search_params("vehicle", dict(search or {}), 72)
    prof = VehicleProfile("vehicle", vehicle, params, grid, 72, limits)
    image_path = _map_image_path(map_path)
    version = file_version([map_path] + ([image_path] if image_path else []))
    return Plant(
        name=name or map_path.stem,
        path=map_path,
        version=version,
        grid=grid,
        profiles={"vehicle": prof},
        default_vehicle="vehicle",
        cache_limits=limits,
    )
