"""The zone-route alternatives of reserved plans (corridor.service.traffic.alternatives): planned
on the background thread after the first ask for a pair, then kept for that pair; every one a
valid plan of the same start and goal along another zone route; a new fleet-state seq is a new pair."""

from __future__ import annotations

import numpy as np
from support.service import default_backend

from corridor.core.path import motion_problems
from corridor.core.request import Algorithm, RouteRequest
from corridor.service.fleet_state import FleetStateHolder
from corridor.service.traffic.alternatives import AlternativesBook, pair_key


def test_alternatives_come_from_the_background_and_are_kept_per_pair():
    backend = default_backend()
    fleet = FleetStateHolder(backend.id)
    route = RouteRequest("11", "15", Algorithm.ROADMAP, "forklift")
    book = AlternativesBook()
    assert book.ready(backend, fleet, route) == []  # queued, not planned on the caller's time
    assert book.wait_idle(120.0)
    found = book.ready(backend, fleet, route)
    assert found, "the default plant has another zone route from 11 to 15"
    assert book.ready(backend, fleet, route) is found  # kept, not planned again
    profile = backend.plant.profile("forklift")
    start, goal = backend.plant.station("11").pose, backend.plant.station("15").pose
    for plan in found:
        poses = np.asarray(plan.path_poses, dtype=float)
        assert np.allclose(poses[0, :2], start[:2], atol=1e-6) and np.allclose(poses[-1, :2], goal[:2], atol=1e-6)
        assert len(profile.checker.path_collisions(poses)) == 0
        assert motion_problems(poses, plan.reply.spacing * 1.6, profile.vehicle.max_curvature) == []
    assert pair_key(backend, 1, route) != pair_key(backend, 0, route)  # another fleet state: planned anew
    at_once = AlternativesBook()  # a plan blocked on its way: planned on the caller's thread
    now = at_once.ready(backend, fleet, route, now=True)
    assert [p.reply.duration for p in now] == [p.reply.duration for p in found]
    assert at_once.ready(backend, fleet, route) is now
