"""Prepared legs on disk (``corridor plant prepare``, ``corridor.service.leg_snapshot``): written,
read back into a fresh plant, every leg checked on reading, the shipped snapshots current, and
the search gate a cold ``serve`` holds while its helper compiles the search kernel."""

from __future__ import annotations

import gzip
import json
import math
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from corridor.core.geometry import wrap_angle
from corridor.core.leg_preparation import prepare_legs
from corridor.core.path import validate_path
from corridor.core.planners import plan_route, route_request
from corridor.core.plant import Plant, default_plant_path, load_plant
from corridor.core.search import PlanStatus, kernel_gate
from corridor.service.leg_snapshot import load_snapshot, snapshot_document, snapshot_path, write_snapshot
from corridor.service.leg_snapshot_file import written_here

MAPS = Path(__file__).resolve().parents[1] / "maps"
CORRIDOR = Path(sys.executable).with_name("corridor")


@pytest.fixture(scope="module")
def prepared() -> Plant:
    """A default plant of this module's own with every prepared leg searched."""
    plant = load_plant(default_plant_path())
    reports = prepare_legs(plant)
    assert all(r.complete and r.failed == 0 for r in reports)
    return plant


def _same_poses(a: np.ndarray, b: np.ndarray) -> bool:
    """Equal within 1e-9 (headings modulo 2 pi: a search gives -pi where sampling gives pi)."""
    return a.shape == b.shape and np.abs(a[:, :2] - b[:, :2]).max() <= 1e-9 \
        and np.abs(wrap_angle(a[:, 2] - b[:, 2])).max() <= 1e-9 and (a[:, 3] == b[:, 3]).all()


def test_a_snapshot_read_back_gives_every_leg_and_the_same_plans(prepared: Plant, tmp_path: Path) -> None:
    out = tmp_path / "default_plant.legs.json.gz"
    written = write_snapshot(prepared, out)
    assert written == len(prepared.profile("forklift").legs) > 50
    fresh = load_plant(default_plant_path())
    read = load_snapshot(fresh, out)
    assert read.skipped is None and read.refused == 0 and read.legs == written
    for (key, leg) in prepared.profile("forklift").legs.items():
        again = fresh.profile("forklift").legs.get(key)
        assert again is not None and _same_poses(leg.poses, again.poses), key
    ids = list(fresh.stations)
    for start, goal in [(a, b) for a in ids[:5] for b in ids[-5:] if a != b]:
        searched = plan_route(prepared, route_request(start, goal, "roadmap"))
        result = plan_route(fresh, route_request(start, goal, "roadmap"))
        assert result.ok and searched.ok
        assert result.legs and all(leg.prepared and leg.cached for leg in result.legs), "a leg was searched"
        assert sum(leg.expansions for leg in result.legs) == 0
        assert _same_poses(searched.path.poses, result.path.poses)
        prof = fresh.profile(result.vehicle)
        step = max(prof.params.path_spacing, 0.05) * 1.5
        assert validate_path(result.path, result.checker, step, step * prof.vehicle.max_curvature * 1.05) == []


def _rewritten(source: Path, out: Path, change) -> Path:
    document = json.loads(gzip.decompress(source.read_bytes()))
    change(document)
    out.write_bytes(gzip.compress(json.dumps(document).encode()))
    return out


def test_every_leg_read_is_checked_and_a_bad_one_refused(prepared: Plant, tmp_path: Path) -> None:
    good = tmp_path / "good.legs.json.gz"
    write_snapshot(prepared, good)
    legs = json.loads(gzip.decompress(good.read_bytes()))["profiles"]["forklift"]["legs"]

    def through_a_wall(doc: dict) -> None:  # the first leg's start moved 3 m sideways: it no longer joins its key
        doc["profiles"]["forklift"]["legs"][0]["start"][1] += 3.0

    def too_tight(doc: dict) -> None:  # a turn tighter than the vehicle's radius
        doc["profiles"]["forklift"]["legs"][1]["motions"][0][0] = 10.0

    def through_the_walls(doc: dict) -> None:  # the same ends, but 30 m straight out and back first
        leg = doc["profiles"]["forklift"]["legs"][2]
        leg["motions"] = [[0.0, 30.0, 1, 1], [0.0, 30.0, -1, 1]] + leg["motions"]

    for change, why in ((through_a_wall, "start"), (too_tight, "not drivable"), (through_the_walls, "collision")):
        fresh = load_plant(default_plant_path())
        read = load_snapshot(fresh, _rewritten(good, tmp_path / f"{change.__name__}.legs.json.gz", change))
        assert read.refused == 1 and read.legs == len(legs) - 1, (change.__name__, read)
        assert why in read.reasons[0]


def test_a_snapshot_of_another_plant_version_or_no_snapshot_is_skipped(prepared: Plant, tmp_path: Path) -> None:
    good = tmp_path / "good.legs.json.gz"
    write_snapshot(prepared, good)
    fresh = load_plant(default_plant_path())
    other = _rewritten(good, tmp_path / "other.legs.json.gz", lambda d: d.update(plant_version="0" * 16))
    assert "plant version" in load_snapshot(fresh, other).skipped
    truncated = tmp_path / "truncated.legs.json.gz"
    truncated.write_bytes(good.read_bytes()[:100])
    assert "unreadable" in load_snapshot(fresh, truncated).skipped
    assert load_snapshot(fresh, tmp_path / "none.legs.json.gz").skipped == "no snapshot file"
    assert len(fresh.profile("forklift").legs) == 0


@pytest.mark.parametrize("plant_file", ["default_plant.yaml", "warehouse_plant.yaml"])
def test_the_shipped_snapshots_are_current(plant_file: str) -> None:
    """maps/*.legs.json.gz hold what preparing the plant gives now: run `corridor plant prepare
    maps/<plant>` after a change to the search, the planners or the plant."""
    path = MAPS / plant_file
    assert written_here(path), f"{snapshot_path(path).name} missing or written by another corridor version"
    plant = load_plant(path)
    prepare_legs(plant)
    now = snapshot_document(plant)
    shipped = json.loads(gzip.decompress(snapshot_path(path).read_bytes()))
    assert shipped["plant_version"] == now["plant_version"]
    for name, profile in now["profiles"].items():
        keys_now = [(tuple(leg["from"]), tuple(leg["to"])) for leg in profile["legs"]]
        keys_shipped = [(tuple(leg["from"]), tuple(leg["to"])) for leg in shipped["profiles"][name]["legs"]]
        assert keys_shipped == keys_now, f"{name}: other legs prepared; run corridor plant prepare maps/{plant_file}"
        for a, b in zip(profile["legs"], shipped["profiles"][name]["legs"], strict=True):
            assert len(a["motions"]) == len(b["motions"]), (name, a["from"], a["to"])
            assert all(math.isclose(x, y, rel_tol=0, abs_tol=1e-12) for ma, mb in zip(a["motions"], b["motions"],
                                                                                       strict=True)
                       for x, y in zip(ma, mb, strict=True)), (name, a["from"], a["to"])


@pytest.mark.service
def test_plant_prepare_writes_the_snapshot_beside_the_plant(tmp_path: Path) -> None:
    from support.small_plant import small_plant_file

    plant_path = small_plant_file(tmp_path)
    done = subprocess.run([str(CORRIDOR), "plant", "prepare", str(plant_path)], capture_output=True, text=True,
                          timeout=600)
    assert done.returncode == 0, done.stderr
    out = snapshot_path(plant_path)
    assert out.exists() and "prepared legs" in done.stdout and str(out) in done.stdout
    plant = load_plant(plant_path)
    read = load_snapshot(plant, out)
    assert read.skipped is None and read.refused == 0 and read.legs > 0
    missing = subprocess.run([str(CORRIDOR), "plant", "prepare", str(tmp_path / "nope.yaml")], capture_output=True,
                             text=True, timeout=120)
    assert missing.returncode != 0 and "nope.yaml" in missing.stderr and "Traceback" not in missing.stderr


def test_a_search_waits_at_the_closed_gate_within_its_deadline(prepared: Plant) -> None:
    """With the gate held, a search whose kernel is not yet compiled in this process would wait;
    here the kernel is compiled, so the gate costs nothing; and a search that must wait times out
    with the reason, then goes on once the gate opens."""
    prof = prepared.profile("forklift")
    start, goal = prepared.stations["13"].pose, prepared.stations["19"].pose
    kernel_gate.hold()
    try:
        assert kernel_gate.held()
        assert kernel_gate.wait_open(time.perf_counter() + 0.05) is None
        late = kernel_gate.still_compiling(time.perf_counter())
        assert late.status is PlanStatus.TIMEOUT and "still being compiled" in late.message
        result = prof.planner.plan(start, goal, heuristic=prof.field(goal))  # compiled here: no wait
        assert result.ok
    finally:
        kernel_gate.release()
    assert not kernel_gate.held() and kernel_gate.wait_open(None) == 0.0


def test_a_snapshot_without_legs_does_not_count_as_one(tmp_path: Path) -> None:
    """A plant whose preparation stored no leg gets no first-answer start (its first plan would
    wait for the search kernel): ``written_here`` needs legs, and `plant prepare` writes none."""
    from corridor.service.leg_snapshot_file import FORMAT, package_version, write_document

    plant_path = tmp_path / "p.yaml"
    empty = {"format": FORMAT, "corridor_version": package_version(), "profiles": {"v": {"legs": []}}}
    write_document(empty, snapshot_path(plant_path))
    assert not written_here(plant_path)
    write_document({**empty, "profiles": {"v": {"legs": [{"from": [0, 0, 0]}]}}}, snapshot_path(plant_path))
    assert written_here(plant_path)
