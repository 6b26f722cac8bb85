"""Time profiles: speed limits of the vehicle profile (defaults and plant file), per-part
constant-speed pieces within every limit, the reply's duration their sum."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml
from support.station_pairs import station_pair_replies

from corridor.core.errors import InputError
from corridor.core.plant import load_plant
from corridor.core.timing import SpeedLimits, part_timing


def test_replies_carry_a_time_profile_within_the_limits():
    limits = SpeedLimits()
    for pair, reply in station_pair_replies().items():
        assert reply.duration > 0 and math.isclose(reply.duration, sum(p.duration for p in reply.parts)), pair
        for part in reply.parts:
            assert math.isclose(sum(s.length for s in part.speeds), part.length, rel_tol=2e-3, abs_tol=2e-3), pair
            assert math.isclose(part.duration, sum(s.length / s.speed for s in part.speeds), rel_tol=1e-9)
            cap = limits.corridor if part.kind == "corridor" else limits.forward
            assert all(0 < s.speed <= cap for s in part.speeds), (pair, part.label)
        # the reverse docking entry is driven at the reverse limit or slower (a free dock-to-dock
        # stretch, the fewest-manoeuvres alternative, ends with its reverse piece)
        last = reply.parts[-1]
        docking = last.speeds if last.kind == "entry" else last.speeds[-1:]
        assert all(s.speed <= limits.reverse for s in docking), pair
        assert reply.duration > reply.metrics.length / limits.corridor


def test_curves_slow_down_to_the_lateral_acceleration_limit():
    radius = 1.6
    th = np.linspace(0.0, math.pi / 2, 40)
    arc = np.column_stack([radius * np.sin(th), radius * (1 - np.cos(th)), th, np.ones_like(th)])
    timing = part_timing(arc, "hybrid_astar", SpeedLimits(lateral_acceleration=0.4))
    assert len(timing.pieces) == 1
    length, speed = timing.pieces[0]
    assert speed <= math.sqrt(0.4 * radius) + 1e-9 and speed > math.sqrt(0.4 * radius) - 0.05 - 1e-6
    assert math.isclose(timing.duration, length / speed)
    line = np.array([[0.0, 0.0, 0.0, -1.0], [-2.0, 0.0, 0.0, -1.0]])
    assert part_timing(line, "exit", SpeedLimits(reverse=0.25)).pieces == ((2.0, 0.25),)


def test_speed_limits_come_from_the_plant_file(small_plant_path):
    data = yaml.safe_load(small_plant_path.read_text())
    data["vehicles"][0]["speed"] = {"forward": 0.5, "reverse": 0.2}
    path = small_plant_path.with_name("slow_plant.yaml")
    path.write_text(yaml.safe_dump(data))
    prof = load_plant(path).profile()
    assert prof.speeds == SpeedLimits(forward=0.5, reverse=0.2)
    with pytest.raises(InputError):
        SpeedLimits(forward=0.0)
