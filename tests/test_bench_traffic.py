"""``corridor bench traffic`` on the default plant, 3 vehicles for 2 simulated minutes."""

from __future__ import annotations

import json

import numpy as np
import pytest

from corridor.core.plant import default_plant_path, load_plant
from corridor.service.cli import main
from corridor.tools.bench_traffic import run_mode
from corridor.tools.spacetime_check import overlaps
from corridor.tools.traffic_routes import RouteBook, corridor_runs, sites_for
from corridor.tools.traffic_sim import MutexSimulation, Simulation

#: A seed whose plain plans (mode none) overlap within the 2 minutes.
SEED = 7


@pytest.fixture(scope="module")
def book() -> RouteBook:
    plant = load_plant(default_plant_path())
    return RouteBook(plant, sites_for(plant, 3, SEED))


def test_none_counts_the_conflicts_the_outside_check_finds(book):
    out = Simulation(book, 3, 120.0, SEED, False).run()
    found = overlaps(out.tracks, book.profile.vehicle)
    assert out.missions > 0 and len(found) > 0  # plain plans of this seed do overlap
    row = run_mode(book, "none", 3, 120.0, SEED, False)
    assert row["conflicts"] == len(found)
    assert row["missions"] == out.missions and row["delay_p95_s"] == pytest.approx(0.0, abs=1e-6)


def _in_corridor(book, track, zone):
    """The times of ``track`` (poses and t) its footprint touches corridor ``zone``, as closed intervals."""
    runs = corridor_runs(book.plant, book.profile, track.poses)
    return [(float(track.t[a + 1] if a + 1 < len(track.t) else track.t[a]), float(track.t[b - 1]))
            for a, b, zones in runs if zone in zones and b - a >= 2]


@pytest.mark.parametrize("delays", [False, True])
def test_mutex_lets_one_vehicle_at_a_time_into_a_corridor(delays):
    plant = load_plant(default_plant_path())
    book = RouteBook(plant, sites_for(plant, 6, SEED))
    out = MutexSimulation(book, 6, 240.0, SEED, delays).run()
    assert out.missions > 0
    corridors = [z.id for z in plant.zones.values() if z.kind == "corridor"]
    seen = 0
    for zone in corridors:
        spans = sorted((s, e, tr.vehicle) for tr in out.tracks for s, e in _in_corridor(book, tr, zone))
        seen += len(spans)
        for (s0, e0, v0), (s1, e1, v1) in zip(spans, spans[1:], strict=False):
            assert v0 == v1 or s1 > e0, f"{v0} and {v1} both in corridor {zone}: {s0:.2f}-{e0:.2f}, {s1:.2f}-{e1:.2f}"
    assert seen > 0  # vehicles did drive through corridors


def test_every_mode_draws_the_same_missions(book):
    """Each vehicle draws its site orders from its own stream: the modes want the same missions."""
    firsts = set()
    for cls in (Simulation, MutexSimulation):
        sim = cls(book, 3, 0.0, SEED, False)
        sim.run()
        firsts.add(tuple(tuple(c.order) for c in sim.cars))
    assert len(firsts) == 1


@pytest.mark.parametrize("delays", [False, True])
def test_reserved_plans_never_overlap(book, delays):
    row = run_mode(book, "reserved", 3, 120.0, SEED, delays)
    assert row["missions"] > 0
    assert row["conflicts"] == 0 and row["deadlocks"] == 0
    assert row["latency_p50_ms"] > 0


def test_reserved_tracks_follow_their_paths(book):
    from corridor.tools.traffic_reserved import ReservedSimulation

    out = ReservedSimulation(book, 3, 120.0, SEED, True).run()
    moved = [tr for tr in out.tracks if len(tr.t) > 1]
    assert moved
    for track in moved:
        assert np.all(np.diff(track.t) >= 0) and track.t[0] >= 0.0
        steps = np.hypot(*np.diff(track.poses[:, :2], axis=0).T)
        speeds = steps[np.diff(track.t) > 0] / np.diff(track.t)[np.diff(track.t) > 0]
        assert speeds.max() <= book.profile.speeds.corridor + 1e-6  # never faster than the profile allows


@pytest.mark.service  # the CLI loads the numba kernels in a helper process
def test_the_command_prints_json_and_refuses_bad_flags(capsys, tmp_path):
    report = tmp_path / "bench.md"
    assert main(["bench", "traffic", "--plant", "default", "--vehicles", "2", "--minutes", "0.5", "--seed", "3",
                 "--json", "--output", str(report)]) == 0
    data = json.loads(capsys.readouterr().out)
    rows = data["results"][0]["rows"]
    assert [r["mode"] for r in rows] == ["none", "mutex", "reserved"]
    assert rows[2]["conflicts"] == 0 and rows[2]["deadlocks"] == 0
    assert "issue25-traffic:begin" in report.read_text()
    for flags, named in ((["--vehicles", "0"], "--vehicles"), (["--plant", "nowhere.yaml"], "--plant"),
                         (["--minutes", "-1"], "--minutes")):
        try:
            code = main(["bench", "traffic", *flags])
        except SystemExit as stop:  # argparse refuses it
            code = stop.code
        err = capsys.readouterr().err
        assert code not in (0, None) and named in err and "Traceback" not in err
