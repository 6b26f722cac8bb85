"""``corridor bench service --uncached``: where an uncached plan's time goes in the service.

For each shipped plant (the default plant and ``maps/warehouse_plant.yaml``) a ``corridor serve``
of that plant alone (prepared before ready) answers, over Zenoh TCP on loopback, station pairs
and pose -> station requests (free poses in machine areas) with ``use_cache: false``, the three
algorithms interleaved per query, the default request (no sampled poses). From each reply's
``timing``: the planner's ``phases.total``, the service overhead ``total_ms - phases.total``
(decode, queue, the service's named phases), each named phase's median and the remainder
outside every named phase (``total_ms`` minus decode, queue, the planner's total and the
service phases of ``corridor.service.outcome.SERVICE_PHASES``).
"""

from __future__ import annotations

import argparse
import math
import os
import random
import statistics
import sys
from pathlib import Path
from typing import Any

import msgspec

from corridor.schemas.keys import plant_key
from corridor.schemas.wire import PlanReply

from .bench_service import _percentile, _start_service, client_session
from .processes import free_port, stop_process

ALGORITHMS = ("roadmap", "waypoint", "hybrid_astar")
#: The service's phases in ``timing.phases`` (``corridor.service.outcome.SERVICE_PHASES``; tools
#: may not import the service).
SERVICE_PHASES = ("admit", "dispatch", "reply_build", "cache_store", "hand_back", "reply_fields")
#: Targets of issue 23: overhead p50 / p99 and the remainder outside named phases (p50), ms.
OVERHEAD_P50_MS, OVERHEAD_P99_MS, REMAINDER_MS = 0.3, 1.0, 0.1


def shipped_plants() -> list[tuple[str, Path]]:
    """The shipped plants: (label, file)."""
    from corridor.core.plant import default_plant_path

    folder = Path(default_plant_path()).parent
    return [("default", Path(default_plant_path())), ("warehouse", folder / "warehouse_plant.yaml")]


def free_area_poses(plant: Any, count: int, seed: int) -> list[tuple[float, float, float]]:
    """``count`` collision-free poses of the default vehicle inside machine areas of ``plant``."""
    from corridor.core.geometry import point_in_rings

    checker = plant.profile().checker
    areas = [z for z in plant.zones.values() if z.kind == "machine_area"]
    rng = random.Random(seed)
    poses: list[tuple[float, float, float]] = []
    for _ in range(200_000):
        if len(poses) >= count or not areas:
            break
        zone = rng.choice(areas)
        x0, y0, x1, y1 = zone.bounds
        x, y, theta = rng.uniform(x0, x1), rng.uniform(y0, y1), rng.uniform(-math.pi, math.pi)
        if point_in_rings(x, y, [[tuple(p) for p in ring] for ring in zone.rings]) and checker.pose_free(x, y, theta):
            poses.append((round(x, 4), round(y, 4), round(theta, 4)))
    return poses


def _queries(plant: Any, quick: bool, seed: int) -> list[tuple[str, Any, Any]]:
    """(kind, start, goal) of the run: station pairs spread over all of them, pose -> station."""
    ids = [int(s) if str(s).isdigit() else s for s in plant.stations]
    pairs = [(a, b) for a in ids for b in ids if a != b]
    count = 12 if quick else 60
    pairs = pairs[:: max(1, len(pairs) // count)][:count]
    rng = random.Random(seed)
    poses = free_area_poses(plant, count, seed)
    out = [("station pair", a, b) for a, b in pairs]
    out += [("pose -> station", list(p), rng.choice(ids)) for p in poses]
    return out


def _one(session: Any, key: str, start: Any, goal: Any, algorithm: str) -> PlanReply:
    payload = msgspec.msgpack.encode({"start": start, "goal": goal, "algorithm": algorithm, "use_cache": False})
    data = next(iter(session.get(key, payload=payload, timeout=60))).ok.payload.to_bytes()
    return msgspec.msgpack.decode(data, type=PlanReply)


def _split(reply: PlanReply) -> dict[str, float]:
    """A reply's times (ms): total, plan, overhead, decode, queue, each service phase, remainder."""
    t = reply.timing
    phases = t.phases
    plan = float(phases.get("total", 0.0))
    named = {name: float(phases.get(name, 0.0)) for name in SERVICE_PHASES}
    out = {"total": t.total_ms, "plan": plan, "overhead": t.total_ms - plan, "decode": t.decode_ms,
           "queue": t.queue_ms, **named}
    out["remainder"] = t.total_ms - plan - t.decode_ms - t.queue_ms - sum(named.values())
    return out


def _measure(label: str, path: Path, quick: bool, seed: int, bar: Any) -> dict[tuple[str, str], list[dict]]:
    """The split times of every ok reply of one plant, by (kind, algorithm)."""
    from corridor.core.plant import load_plant

    plant = load_plant(path)
    queries = _queries(plant, quick, seed)
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    print(f"{label}: corridor serve --plant {path.name} ...", file=sys.stderr)
    service, _, _ = _start_service(endpoint, extra=["--plant", str(path)])
    rows: dict[tuple[str, str], list[dict]] = {}
    try:
        session = client_session(endpoint)
        key = plant_key(plant.name, "plan")
        for _kind, start, goal in queries[:3]:  # warm-up, not counted
            for algorithm in ALGORITHMS:
                _one(session, key, start, goal, algorithm)
        for kind, start, goal in bar(queries, desc=label, unit="query"):
            for algorithm in ALGORITHMS:
                reply = _one(session, key, start, goal, algorithm)
                bucket = rows.setdefault((kind, algorithm), [])
                if reply.status == "ok":
                    bucket.append(_split(reply))
                else:
                    bucket.append({"failed": 1.0})
        session.close()
    finally:
        stop_process(service)
    return rows


def _med(values: list[float]) -> float:
    return statistics.median(values) if values else float("nan")


def run_uncached_bench(args: argparse.Namespace) -> int:
    """Run it on both shipped plants, print the table, write it to the report unless ``--no-write``."""
    from corridor.tools.benchmark_report import machine_description, progress_of, write_report

    quick = bool(getattr(args, "quick", False))
    bar = progress_of(args)
    load_before = os.getloadavg()[0]
    results = {label: _measure(label, path, quick, 23 + i, bar) for i, (label, path) in enumerate(shipped_plants())}
    columns = ["decode", "admit", "queue", "dispatch", "reply_build", "cache_store", "hand_back", "reply_fields"]
    lines = [
        "## Service, uncached plans (`corridor bench service --uncached`)",
        "",
        f"Machine: {machine_description()}. {'Quick run. ' if quick else ''}One `corridor serve` per plant "
        "(prepared before ready), client in this process, Zenoh TCP on loopback; `use_cache: false`, no sampled "
        f"poses. Load average (1 min) at the start / end: {load_before:.2f} / {os.getloadavg()[0]:.2f}. "
        "Medians in ms; overhead = `total_ms - phases.total`; remainder = outside every named phase.",
        "",
        "| plant | requests | algorithm | ok | total | plan | overhead p50 | overhead p99 | "
        + " | ".join(columns) + " | remainder p50 | remainder p99 |",
        "|---|---|---|---:|" + "---:|" * (6 + len(columns)),
    ]
    checks = []
    for label, rows in results.items():
        pooled: list[dict] = []
        for (kind, algorithm), replies in rows.items():
            ok = [r for r in replies if "failed" not in r]
            pooled += ok
            col = {name: [r[name] for r in ok] for name in ok[0]} if ok else {}

            def p(name: str, q: float, col: dict = col) -> float:
                return _percentile(col.get(name, []), q)

            lines.append(
                f"| {label} | {kind} | {algorithm} | {len(ok)}/{len(replies)} | {_med(col.get('total', [])):.3f} | "
                f"{_med(col.get('plan', [])):.3f} | {p('overhead', 0.5):.3f} | {p('overhead', 0.99):.3f} | "
                + " | ".join(f"{_med(col.get(c, [])):.3f}" for c in columns)
                + f" | {p('remainder', 0.5):.3f} | {p('remainder', 0.99):.3f} |"
            )
        over = [r["overhead"] for r in pooled]
        rest = [r["remainder"] for r in pooled]
        checks += [
            (f"{label}: overhead p50 <= {OVERHEAD_P50_MS} ms", _percentile(over, 0.5) <= OVERHEAD_P50_MS,
             f"{_percentile(over, 0.5):.3f} ms"),
            (f"{label}: overhead p99 <= {OVERHEAD_P99_MS} ms", _percentile(over, 0.99) <= OVERHEAD_P99_MS,
             f"{_percentile(over, 0.99):.3f} ms"),
            (f"{label}: outside named phases p50 <= {REMAINDER_MS} ms", _percentile(rest, 0.5) <= REMAINDER_MS,
             f"{_percentile(rest, 0.5):.3f} ms (p99 {_percentile(rest, 0.99):.3f})"),
        ]
    lines += ["", "| target (all ok replies of the plant) | met | measured |", "|---|---|---|"]
    lines += [f"| {name} | {'yes' if ok else '**no**'} | {value} |" for name, ok, value in checks]
    markdown = "\n".join(lines) + "\n"
    print(markdown)
    path = write_report("service-uncached", markdown, args)
    if path is not None:
        print(f"written to {path}", file=sys.stderr)
    return 0
