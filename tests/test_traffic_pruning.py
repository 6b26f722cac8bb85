"""The exact skips of zone-route alternatives (corridor.service.traffic.pruning) on the default
plant: a path whose body crosses a vehicle standing since before the departure is one the
scheduler blocks, and a plan's free-running duration is the scheduler's arrival without waits."""

from __future__ import annotations

import random

import numpy as np
import pytest
from support.traffic_scenario import WindowTable, default_grid, planned

from corridor.core.traffic.schedule import Blocked, TrafficSettings, schedule, standing_windows, time_path
from corridor.service.reservations.embedded import EmbeddedStore
from corridor.service.traffic.pruning import (
    body_cells,
    body_points,
    covered_cells,
    first_stand,
    free_running_s,
    stand_blocked,
    stand_in_the_way,
)

T0 = 1_800_000_000.0
SETTINGS = TrafficSettings()
PAIRS = (("11", "15"), ("14", "12"), ("13", "18"), ("16", "23"))


def test_a_path_crossing_a_standing_vehicle_is_one_the_scheduler_blocks(default_plant):
    profile = default_plant.profile(None)
    grid = default_grid()
    points = body_points(profile, SETTINGS.margin_m)
    assert len(points) > 4  # the hull's corners and the reference point inside it
    rng = random.Random(5)
    crossing = passing = 0
    for start, goal in PAIRS:
        path, parts = planned(start, goal)
        for _ in range(15):
            store = WindowTable()
            # a vehicle standing on a pose of another path, or just beside this one
            other, _ = planned(*rng.choice(PAIRS))
            pose = other.poses[rng.randrange(5, len(other.poses) - 5), :3].copy()
            pose[:2] += rng.uniform(-2.5, 2.5), rng.uniform(-2.5, 2.5)
            store.grant("standing", standing_windows(grid, profile, pose, T0 - 5.0, "standing", SETTINGS), T0 - 5.0)
            lookup = store.lookup_for("mover")
            stand = stand_in_the_way(grid, path.poses, points, lookup, T0 + SETTINGS.margin_s, 1e300)
            # the service's read: the embedded store's open-ended index, the body's cells kept per path
            embedded = EmbeddedStore(None)
            embedded.grant("p", "standing", standing_windows(grid, profile, pose, T0 - 5.0, "standing", SETTINGS),
                           T0 - 5.0)
            body = body_cells(grid, path.poses, points)
            assert first_stand(body, embedded.open_ended("p", body.name_set, "mover"), T0 + SETTINGS.margin_s) == stand
            assert embedded.open_ended("p", body.name_set, "standing") == {}
            embedded.close()
            crosses = stand is not None
            if crosses:  # named as the scheduler names a vehicle standing in the way
                assert stand.vehicle == "standing" and stand.resource in store.by_resource
                said = stand_blocked("mover", stand)
                assert (said.vehicle, said.resource) == (stand.vehicle, stand.resource)
                assert "stands on" in said.reason and "'mover'" in said.reason
            try:
                schedule(grid, profile, path.poses, parts, T0, "mover", lookup, SETTINGS)
                blocked = False
            except Blocked as caught:
                blocked = caught.vehicle == "standing"
            assert blocked or not crosses, (start, goal, pose)  # never a skip the scheduler would have granted
            crossing += crosses
            passing += not blocked
    assert crossing and passing, "the poses should both cross and miss some paths (else this test cannot fail)"


def test_a_stand_that_begins_after_the_departure_is_not_in_the_way(default_plant):
    profile = default_plant.profile(None)
    path, _ = planned("11", "15")
    pose = path.poses[len(path.poses) // 2, :3]
    store = WindowTable()
    later = T0 + 3600.0  # a vehicle that will stand there an hour after: the path may pass first
    store.grant("later", standing_windows(default_grid(), profile, pose, later, "later", SETTINGS), later)
    points = body_points(profile, SETTINGS.margin_m)
    assert set(covered_cells(default_grid(), path.poses[len(path.poses) // 2:][:1], points)) & set(
        store.by_resource)
    assert stand_in_the_way(default_grid(), path.poses, points, store.lookup_for("m"), T0 + 1.0, 1e300) is None
    found = stand_in_the_way(default_grid(), path.poses, points, store.lookup_for("m"), later + 1.0, 1e300)
    assert found is not None and found.vehicle == "later"


@pytest.mark.parametrize(("start", "goal"), PAIRS)
def test_the_free_running_duration_is_the_arrival_without_waits(start, goal):
    path, parts = planned(start, goal)
    tau = time_path(path.poses, [p[:3] for p in parts], [p[3] for p in parts], T0)
    assert free_running_s(parts) == pytest.approx(float(tau[-1] - T0), abs=1e-6)
    assert np.all(np.diff(tau) >= 0)
