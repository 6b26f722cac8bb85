"""``corridor compare`` statistics: per-pair comparisons against hybrid_astar on the same pair."""

from __future__ import annotations

import pytest

from corridor.service.commands.compare import Row, summarize


def test_per_pair_cusps_length_and_speed_up_against_hybrid_astar() -> None:
    rows = [
        Row("1", "2", "hybrid_astar", "ok", 40.0, length=50.0, cusps=1),
        Row("1", "2", "roadmap", "ok", 4.0, length=55.0, cusps=3),
        Row("2", "1", "hybrid_astar", "ok", 30.0, length=40.0, cusps=1),
        Row("2", "1", "roadmap", "ok", 10.0, length=40.0, cusps=1),
        Row("1", "3", "hybrid_astar", "no_path", 5.0),
        Row("1", "3", "roadmap", "ok", 1.0, length=10.0, cusps=1),
    ]
    by = {s["algorithm"]: s for s in summarize(rows, ["hybrid_astar", "roadmap"])}
    road = by["roadmap"]
    assert road["success"] == 3 and road["total_cusps"] == 5 and road["cusps_per_pair"] == pytest.approx(5 / 3)
    assert road["more_cusps_than_hybrid"] == pytest.approx(0.5)  # of the 2 pairs hybrid_astar solved
    assert road["length_ratio"] == pytest.approx((1.1 + 1.0) / 2)
    assert road["speedup"] == pytest.approx((10.0 + 3.0) / 2)
    assert road["max_ms"] == 10.0
    assert by["hybrid_astar"]["success"] == 2 and by["hybrid_astar"]["more_cusps_than_hybrid"] == 0.0
