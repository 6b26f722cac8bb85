"""Telemetry: histogram percentiles, per-algorithm aggregates that add up, record publishing."""

from __future__ import annotations

import random
import threading

import msgspec
import numpy as np

from corridor.schemas.wire import RequestRecord
from corridor.service.telemetry import LogHistogram, Telemetry


def test_histogram_percentiles_within_two_percent_of_numpy():
    rng = random.Random(4)
    values = [rng.lognormvariate(0.0, 1.5) for _ in range(20_000)]
    hist = LogHistogram()
    for v in values:
        hist.add(v)
    for q in (0.5, 0.95, 0.99):
        exact = float(np.quantile(values, q, method="inverted_cdf"))
        assert abs(hist.percentile(q) - exact) <= 0.021 * exact + 1e-9
    stats = hist.stats()
    assert stats.count == len(values)
    assert abs(stats.mean_ms - sum(values) / len(values)) < 1e-9 * len(values)
    assert stats.max_ms == max(values)
    assert stats.p50_ms <= stats.p95_ms <= stats.p99_ms <= stats.max_ms


def test_histogram_of_tiny_and_zero_durations():
    hist = LogHistogram()
    for v in (0.0, 0.0001, 0.0005):
        hist.add(v)
    assert hist.percentile(0.99) <= 0.001
    assert LogHistogram().stats().count == 0


def _record(algorithm: str, status: str, cache: str, total: float, code: str | None = None) -> RequestRecord:
    return RequestRecord(
        plant="p",
        algorithm=algorithm,
        status=status,
        cache=cache,
        total_ms=total,
        error_code=code,
        plan_ms=total,
    )


def test_aggregates_add_up_per_algorithm_and_in_total():
    published: list[bytes] = []
    done = threading.Event()

    def publish(data: bytes) -> None:
        published.append(data)
        if len(published) == 7:
            done.set()

    telemetry = Telemetry("p", "inst", publish)
    records = [
        _record("roadmap", "ok", "miss", 8.0),
        _record("roadmap", "ok", "hit", 0.2),
        _record("roadmap", "ok", "shared", 5.0),
        _record("roadmap", "error", "miss", 1.0, "no_path"),
        _record("waypoint", "ok", "off", 12.0),
        _record("waypoint", "error", "miss", 0.1, "bad_request"),
        _record("", "error", "miss", 0.1, "bad_request"),
    ]
    for _ in range(8):
        telemetry.begin()
    for record in records:
        telemetry.finish(record)
    summary = telemetry.summary("v1")
    assert summary.requests == 8 and summary.replies == 7 and summary.in_flight == 1
    assert summary.hits + summary.misses + summary.errors == summary.replies
    assert (summary.hits, summary.shared, summary.misses, summary.errors) == (2, 1, 2, 3)
    assert summary.errors_by_code == {"no_path": 1, "bad_request": 2}
    assert abs(summary.hit_ratio - 0.5) < 1e-12
    by_name = {a.algorithm: a for a in summary.algorithms}
    assert set(by_name) == {"roadmap", "waypoint", "unknown"}
    road = by_name["roadmap"]
    assert (road.replies, road.hits, road.misses, road.errors) == (4, 2, 1, 1)
    assert road.total.count == 4 and road.hit_total.count == 2 and road.miss_total.count == 1
    assert road.plan.count == 1 and abs(road.plan.p50_ms - 8.0) <= 0.17
    assert done.wait(5)
    telemetry.close()
    decoded = [msgspec.msgpack.decode(b, type=RequestRecord) for b in published]
    assert decoded == records
    assert telemetry.dropped == 0 and telemetry.published == 7


def test_publishing_failures_do_not_stop_aggregation():
    def publish(_data: bytes) -> None:
        raise RuntimeError("session closed")

    telemetry = Telemetry("p", publish=publish)
    telemetry.begin()
    telemetry.finish(_record("roadmap", "ok", "hit", 0.1))
    telemetry.close()
    assert telemetry.summary().replies == 1
    assert telemetry.dropped == 1


def test_counts_other_queries():
    telemetry = Telemetry("p")
    telemetry.count_query("health")
    telemetry.count_query("health")
    telemetry.count_query("stations")
    assert telemetry.summary().queries == {"health": 2, "stations": 1}
