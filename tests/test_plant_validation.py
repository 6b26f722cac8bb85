"""Plant validation: each error names the element and the numbers."""

from __future__ import annotations

from pathlib import Path

import pytest
from support.small_plant import segment, small_plant_file

from corridor.core.errors import PlantError
from corridor.core.plant import load_plant, validate_plant_file


def errors_of(tmp_path: Path, mutate, **kw) -> list[str]:
    report = validate_plant_file(small_plant_file(tmp_path, mutate, **kw))
    return report.errors


def test_small_plant_is_valid(tmp_path: Path) -> None:
    report = validate_plant_file(small_plant_file(tmp_path))
    assert report.ok, report.errors
    assert report.summary["stations"] == 3


def test_unknown_and_duplicate_ids(tmp_path: Path) -> None:
    def mutate(p: dict) -> None:
        p["connections"].append({"zones": ["A", "Z9"]})
        p["stations"].append(dict(p["stations"][0]))
        p["segments"][0]["to_node"] = 999
        p["stations"][1]["node"] = 777

    errs = errors_of(tmp_path, mutate)
    assert any("unknown zone 'Z9'" in e for e in errs)
    assert any("duplicate station id '1'" in e for e in errs)
    assert any("segment C1:A>B: unknown to_node 999" in e for e in errs)
    assert any("station 2: unknown node 777" in e for e in errs)
    with pytest.raises(PlantError) as info:
        load_plant(small_plant_file(tmp_path / "again", mutate))
    assert len(info.value.problems) == len(errs)


def test_station_outside_every_zone(tmp_path: Path) -> None:
    def mutate(p: dict) -> None:
        p["zones"] = [z for z in p["zones"] if z["id"] != "A"]
        p["connections"] = [c for c in p["connections"] if "A" not in c["zones"]]

    errs = errors_of(tmp_path, mutate)
    assert any(e.startswith("station 1: docking pose (5.000, 10.800") and "outside every zone" in e for e in errs)


def test_segment_not_joining_its_node(tmp_path: Path) -> None:
    def mutate(p: dict) -> None:
        segment(p, "C1:A>B")["control_points"][0] = [8.3, 4.0]

    errs = errors_of(tmp_path, mutate)
    assert any("segment C1:A>B: does not join node 100" in e and "0.200 m" in e for e in errs), errs


def test_heading_mismatch_at_a_shared_node(tmp_path: Path) -> None:
    def mutate(p: dict) -> None:
        # the exit of station 1 leaves the dock sideways: heading differs from the entry's at node 1
        exit1 = segment(p, "exit1")
        x, y = exit1["control_points"][0]
        exit1["control_points"][1] = [x + 1.5, y]

    errs = errors_of(tmp_path, mutate)
    assert any(
        e.startswith(
            "node 1: heading mismatch: segment entry1 arrives with heading -1.571 rad, segment exit1 "
            "leaves with 0.000 rad"
        )
        for e in errs
    ), errs


def test_curvature_over_the_limit(tmp_path: Path) -> None:
    def mutate(p: dict) -> None:
        # a 1 m quarter turn into the dock of station 1 (the vehicle needs 1.6 m)
        segment(p, "entry1")["control_points"] = [[4.0, 9.8], [4.5523, 9.8], [5.0, 10.2477], [5.0, 10.8]]
        next(n for n in p["nodes"] if n["id"] == 21).update(x=4.0, y=9.8)

    errs = errors_of(tmp_path, mutate)
    hit = [e for e in errs if e.startswith("segment entry1: curvature")]
    assert hit and "exceeds 1/R_min = 0.6250 1/m of vehicle forklift" in hit[0], errs
    kappa = float(hit[0].split("curvature ")[1].split(" ")[0])
    assert 0.9 < kappa < 1.2


def test_swept_footprint_collision(tmp_path: Path) -> None:
    def mutate(p: dict) -> None:
        seg = segment(p, "C1:A>B")
        seg["control_points"] = [[8.5, 4.0], [17.5, 4.0]]
        seg_b = segment(p, "C2:A>B")
        seg_b["control_points"] = [[8.5, 10.0], [12.0, 10.0], [14.0, 10.6], [17.5, 10.6]]

    errs = errors_of(tmp_path, mutate)
    hit = [e for e in errs if e.startswith("segment C2:A>B: swept footprint of vehicle forklift hits an obstacle")]
    assert hit, errs
    assert not any(e.startswith("segment C1:A>B: swept") for e in errs)


def test_unreachable_station(tmp_path: Path) -> None:
    def mutate(p: dict) -> None:
        p["connections"] = [c for c in p["connections"] if "B" not in c["zones"]]

    errs = errors_of(tmp_path, mutate)
    assert any(e.startswith("station 2 (zone B) is unreachable from station(s) ['1']") for e in errs), errs


def test_self_intersecting_zone_polygon(tmp_path: Path) -> None:
    def mutate(p: dict) -> None:
        zone = next(z for z in p["zones"] if z["id"] == "A")
        del zone["rect"]
        zone["polygon"] = [[0.5, 0.5], [10, 13.5], [10, 0.5], [0.5, 13.5]]

    errs = errors_of(tmp_path, mutate)
    assert any(e.startswith("zone A: polygon is self-intersecting: edge 0 [0.5, 0.5]-[10.0, 13.5]") for e in errs), errs


def test_wrong_types_name_the_element(tmp_path: Path) -> None:
    def mutate(p: dict) -> None:
        p["zones"][1]["rect"] = "wide"
        p["vehicles"][0]["min_turning_radius"] = -1
        p["segments"][2]["direction"] = "sideways"

    with pytest.raises(PlantError) as info:
        load_plant(small_plant_file(tmp_path, mutate))
    text = "\n".join(info.value.problems)
    assert "zones[1](id=B).rect" in text
    assert "vehicles[0](id=forklift).min_turning_radius" in text
    assert "segments[2](id=C2:A>B).direction" in text


def test_unknown_search_parameter(tmp_path: Path) -> None:
    def mutate(p: dict) -> None:
        p["vehicles"][0]["search"] = {"reverse_penaltyy": 3.0}

    with pytest.raises(PlantError) as info:
        load_plant(small_plant_file(tmp_path, mutate))
    assert "reverse_penaltyy" in str(info.value)
