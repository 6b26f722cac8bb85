"""Hard goals for ``corridor bench core --hard``: free poses a plant can reach that a plain Hybrid A*
search finds hard: pressed against a wall of a lane, a machine area or a station front, with the
heading along or against the lane. Drawn with a fixed seed on each shipped plant and kept only
when proven reachable (a search with a long budget found a valid, continuously checked path);
the kept queries live in ``maps/hard_goals.json`` (package data of ``corridor.maps``), which
``python -m corridor.tools.hard_goals`` rewrites from a checkout (minutes: every candidate is
searched)."""

from __future__ import annotations

import json
import math
import sys
import time
from dataclasses import replace
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from corridor.core.path import validate_path
from corridor.core.plant import Plant, load_plant, shipped_plant_path
from corridor.core.search import HybridAStar

#: The data file the bench reads.
HARD_GOALS_FILE = Path(str(resources.files("corridor.maps") / "hard_goals.json"))
SEED = 23
PLANTS = ("default", "warehouse")
PER_KIND = 5  # candidates kept per kind and plant
KINDS = ("lane_wall", "station_front", "area_wall")
PROOF_SECONDS = 20.0  # the long search that proves a goal reachable
#: Hand-listed queries (issue 23's hard goal), checked like the drawn ones.
LISTED = {"default": [{"kind": "issue 23", "start": [8.53, 34.38, 1.79], "goal": [56.03, 38.53, 3.125]}]}


def load_hard_goals(path: Path = HARD_GOALS_FILE) -> dict[str, list[dict[str, Any]]]:
    """plant name -> its hard queries: ``start`` (a station id or [x, y, theta]), ``goal``
    [x, y, theta], ``kind``."""
    return json.loads(path.read_text(encoding="utf-8"))["plants"]


def _wall_pose(plant: Plant, pose, side: int, keep_off: float) -> tuple[float, float, float] | None:
    """``pose`` moved sideways (``side`` +1 left, -1 right of its heading) in 1 cm steps until the
    footprint would touch a wall, then ``keep_off`` metres back; None when no free pose."""
    checker = plant.profile().checker
    x, y, th = (float(v) for v in pose)
    if not checker.pose_free(x, y, th):
        return None
    nx, ny = -math.sin(th) * side, math.cos(th) * side
    shift = 0.0
    while shift < 3.0 and checker.pose_free(x + nx * (shift + 0.01), y + ny * (shift + 0.01), th):
        shift += 0.01
    if shift >= 3.0:
        return None  # no wall on that side
    shift = max(0.0, shift - keep_off)
    if shift < 0.1:
        return None  # not moved towards a wall: not what this set is for
    goal = (round(x + nx * shift, 3), round(y + ny * shift, 3), round(th, 3))
    return goal if checker.pose_free(*goal) else None


def _base_poses(plant: Plant, kind: str, rng: np.random.Generator) -> list:
    """Poses to press against a wall: lane samples, station attachments, or free points of the
    machine areas with a random heading."""
    if kind == "lane_wall":
        segs = [s for s in plant.segments.values() if s.kind == "corridor"] or list(plant.segments.values())
        seg = segs[int(rng.integers(len(segs)))]
        return [seg.poses[int(rng.integers(len(seg.poses)))][:3]]
    if kind == "station_front":
        ids = sorted(plant.stations)
        return [plant.station(ids[int(rng.integers(len(ids)))]).attachment]
    checker = plant.profile().checker
    free = np.argwhere(checker.distance > checker.circles[0, 2] + 0.3)
    r, c = free[int(rng.integers(len(free)))]
    res = checker.grid.resolution
    return [(float(c * res + res / 2), float(r * res + res / 2), float(rng.uniform(-math.pi, math.pi)))]


def candidates(plant: Plant, rng: np.random.Generator, per_kind: int) -> list[dict[str, Any]]:
    """``per_kind`` x 3 drawn queries per kind (from a random station), heading along or against."""
    ids = sorted(plant.stations)
    out = []
    for kind in KINDS:
        drawn, tries = 0, 0
        while drawn < 3 * per_kind and tries < 200:
            tries += 1
            x, y, th = (float(v) for v in _base_poses(plant, kind, rng)[0])
            if rng.random() < 0.5:
                th = math.atan2(math.sin(th + math.pi), math.cos(th + math.pi))  # against the lane
            goal = _wall_pose(plant, (x, y, th), 1 if rng.random() < 0.5 else -1, float(rng.uniform(0.02, 0.06)))
            if goal is None:
                continue
            out.append({"kind": kind, "start": ids[int(rng.integers(len(ids)))], "goal": list(goal)})
            drawn += 1
    return out


def proven_path_ms(plant: Plant, query: dict[str, Any]) -> float | None:
    """Milliseconds a search with ``PROOF_SECONDS`` took to find a valid path, None if it found none."""
    prof = plant.profile()
    planner = HybridAStar(prof.checker, replace(prof.planner.params, max_planning_time=PROOF_SECONDS))
    start = query["start"]
    start = plant.station(start).pose if isinstance(start, str) else tuple(start)
    t0 = time.perf_counter()
    result = planner.plan(tuple(float(v) for v in start), tuple(query["goal"]))
    if not result.ok or result.path is None:
        return None
    if validate_path(result.path, prof.checker, 0.08) or len(prof.checker.path_collisions(result.path.poses)):
        return None
    return (time.perf_counter() - t0) * 1000.0


def generate(per_kind: int = PER_KIND) -> dict[str, Any]:
    """The data file's content: per plant the listed queries and ``per_kind`` reachable drawn ones per kind."""
    plants: dict[str, list] = {}
    for i, name in enumerate(PLANTS):
        plant = load_plant(shipped_plant_path(name))
        rng = np.random.default_rng(SEED + i)
        kept = []
        for query in LISTED.get(name, []):
            if proven_path_ms(plant, query) is not None:
                kept.append(query)
        counts = dict.fromkeys(KINDS, 0)
        for query in candidates(plant, rng, per_kind):
            if counts[query["kind"]] >= per_kind:
                continue
            ms = proven_path_ms(plant, query)
            print(f"{name} {query}: {'reachable' if ms is not None else 'not proven'}", file=sys.stderr, flush=True)
            if ms is not None:
                counts[query["kind"]] += 1
                kept.append(query)
        plants[name] = kept
    return {"generator": "python -m corridor.tools.hard_goals", "seed": SEED, "proof_seconds": PROOF_SECONDS,
            "plants": plants}


if __name__ == "__main__":
    HARD_GOALS_FILE.write_text(json.dumps(generate(), indent=1) + "\n", encoding="utf-8")
    print(f"written {HARD_GOALS_FILE}", file=sys.stderr)
