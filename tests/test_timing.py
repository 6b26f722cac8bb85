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


def _reference_timing(poses: np.ndarray, kind: str, limits: SpeedLimits) -> tuple:
    """The time profile by the definition, one numpy step at a time (what the kernel replaced)."""
    from corridor.core.geometry import wrap_angle

    d = np.diff(poses[:, :2], axis=0)
    ds = np.hypot(d[:, 0], d[:, 1])
    kappa = np.abs(wrap_angle(np.diff(poses[:, 2]))) / np.maximum(ds, 1e-12)
    gear = poses[:-1, 3]
    cap = np.where(gear < 0, limits.reverse, limits.corridor if kind == "corridor" else limits.forward)
    speed = np.minimum(cap, np.sqrt(limits.lateral_acceleration / np.maximum(kappa, 1e-12)))
    speed = np.maximum(np.floor(speed / 0.05 + 1e-9) * 0.05, 0.05)
    speed = np.where(speed >= cap - 1e-12, cap, speed)
    pieces: list[list[float]] = []
    for length, v in zip(ds.tolist(), speed.tolist(), strict=True):
        if pieces and pieces[-1][1] == v:
            pieces[-1][0] += length
        else:
            pieces.append([length, v])
    return tuple((a, round(b, 6)) for a, b in pieces), float(sum(a / b for a, b in pieces))


@pytest.mark.parametrize("kind", ["hybrid_astar", "corridor", "exit"])
def test_the_time_profile_kernel_equals_the_definition_exactly(kind):
    rng = np.random.default_rng(5)
    limits = SpeedLimits(forward=1.1, reverse=0.35, corridor=1.4, lateral_acceleration=0.45)
    for n in (2, 3, 17, 240):
        steps = rng.uniform(0.0, 0.2, n)
        heading = np.cumsum(rng.normal(0.0, 0.08, n))
        gear = np.where(rng.random(n) < 0.3, -1.0, 1.0)
        gear[: n // 2] = gear[0]  # runs of one gear, as paths have
        xy = np.cumsum(np.column_stack([steps * np.cos(heading), steps * np.sin(heading)]), axis=0)
        poses = np.column_stack([xy, heading, gear])
        timing = part_timing(poses, kind, limits)
        assert (timing.pieces, timing.duration) == _reference_timing(poses, kind, limits), n
