"""``corridor bench service --requests pose-station``: fleet-shaped requests through the service.

The request a fleet manager sends most is "this vehicle, wherever it stands, to that station".
For each shipped plant a ``corridor serve`` of that plant alone (prepared before ready, warmed
up) answers, over Zenoh TCP on loopback, requests from random collision-free poses of the
default vehicle in machine areas, in lanes (corridor zones) and at junctions (corridor zones
next to another corridor) to random stations (fixed seed), with ``use_cache: false``, the three
algorithms interleaved per request. Per algorithm: ``total_ms`` (the service's time) p50 / p95 /
max, the per-request median speed-up over ``hybrid_astar`` and how often a plan has more cusps
than ``hybrid_astar``'s for the same request (issue 23's targets).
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
from .bench_uncached import ALGORITHMS, shipped_plants
from .processes import free_port, stop_process

#: Where the start poses are drawn, in turn.
POSE_KINDS = ("machine area", "lane", "junction")
#: The start of the alternative of a plan that is Hybrid A*'s own (core.planners.free_ends).
TOOK_HA = "free Hybrid A* from the start to the goal pose"
#: Issue 23's targets: roadmap p50 speed-up, the share of requests with more cusps than hybrid_astar.
SPEEDUP_P50, MORE_CUSPS_SHARE = 3.0, 0.02


def pose_zones(plant: Any) -> dict[str, list[Any]]:
    """The zones each kind of start pose is drawn in: machine areas, corridors (lanes) and the
    corridors that meet another corridor (junctions)."""
    corridors = [z for z in plant.zones.values() if z.kind == "corridor"]
    junctions = [
        z for z in corridors
        if any(plant.zones[n].kind == "corridor" for n in plant.topology.neighbors(z.id))
    ] if plant.topology.number_of_nodes() else []
    areas = [z for z in plant.zones.values() if z.kind == "machine_area"]
    return {"machine area": areas, "lane": [z for z in corridors if z not in junctions], "junction": junctions}


def free_poses(plant: Any, count: int, seed: int) -> list[tuple[str, tuple[float, float, float]]]:
    """``count`` (kind, pose): collision-free poses of the default vehicle, the kinds of
    ``POSE_KINDS`` in turn (kinds the plant lacks are skipped)."""
    from corridor.core.geometry import point_in_rings

    checker = plant.profile().checker
    zones = {kind: found for kind, found in pose_zones(plant).items() if found}
    kinds = [k for k in POSE_KINDS if k in zones]
    rng = random.Random(seed)
    out: list[tuple[str, tuple[float, float, float]]] = []
    for _ in range(400_000):
        if len(out) >= count or not kinds:
            break
        kind = kinds[len(out) % len(kinds)]
        zone = rng.choice(zones[kind])
        x0, y0, x1, y1 = zone.bounds
        x, y, theta = rng.uniform(x0, x1), rng.uniform(y0, y1), rng.uniform(-math.pi, math.pi)
        rings = [[tuple(p) for p in ring] for ring in zone.rings]
        if point_in_rings(x, y, rings) and checker.pose_free(x, y, theta):
            out.append((kind, (round(x, 4), round(y, 4), round(theta, 4))))
    return out


def pose_station_requests(plant: Any, count: int, seed: int) -> list[tuple[str, list[float], Any]]:
    """(kind, start pose, goal station) of one run: ``free_poses`` to random stations."""
    ids = [int(s) if str(s).isdigit() else s for s in plant.stations]
    rng = random.Random(seed + 1)
    return [(kind, list(pose), rng.choice(ids)) for kind, pose in free_poses(plant, count, seed)]


def _plan(session: Any, key: str, start: Any, goal: Any, algorithm: str) -> PlanReply:
    payload = msgspec.msgpack.encode({"start": start, "goal": goal, "algorithm": algorithm, "use_cache": False})
    data = next(iter(session.get(key, payload=payload, timeout=60))).ok.payload.to_bytes()
    return msgspec.msgpack.decode(data, type=PlanReply)


def measure_plant(path: Path, count: int, seed: int, bar: Any) -> list[dict[str, Any]]:
    """One row per request: its kind, and per algorithm (total_ms, cusps) or None when it failed."""
    from corridor.core.plant import load_plant

    plant = load_plant(path)
    requests = pose_station_requests(plant, count, seed)
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    print(f"{path.name}: corridor serve --plant {path.name} ...", file=sys.stderr)
    service, _, _ = _start_service(endpoint, extra=["--plant", str(path)])
    rows: list[dict[str, Any]] = []
    try:
        session = client_session(endpoint)
        key = plant_key(plant.name, "plan")
        for _kind, start, goal in requests[:3]:  # warm-up, not counted
            for algorithm in ALGORITHMS:
                _plan(session, key, start, goal, algorithm)
        for i, (kind, start, goal) in enumerate(bar(requests, desc=path.stem, unit="request")):
            row: dict[str, Any] = {"kind": kind, "start": start, "goal": goal}
            # the order turns per request: the first plan towards a goal expands its field for the others
            for algorithm in ALGORITHMS[i % 3:] + ALGORITHMS[: i % 3]:
                reply = _plan(session, key, start, goal, algorithm)
                ok = reply.status == "ok" and reply.metrics is not None
                row[algorithm] = (reply.timing.total_ms, reply.metrics.cusps) if ok else None
                row[f"{algorithm} took hybrid_astar's plan"] = ok and (reply.alternative or "").startswith(TOOK_HA)
            rows.append(row)
        session.close()
    finally:
        stop_process(service)
    return rows


def summary_lines(label: str, rows: list[dict[str, Any]]) -> tuple[list[str], list[tuple[str, bool, str]]]:
    """The table rows of one plant and its target checks (name, met, measured)."""
    lines: list[str] = []
    p50s: dict[str, float] = {}
    p95s: dict[str, float] = {}
    more_share: dict[str, float] = {}
    for algorithm in ALGORITHMS:
        ok = [r for r in rows if r[algorithm] is not None]
        times = [r[algorithm][0] for r in ok]
        both = [r for r in ok if r["hybrid_astar"] is not None]
        ratios = [r["hybrid_astar"][0] / max(r[algorithm][0], 1e-6) for r in both]
        more = sum(1 for r in both if r[algorithm][1] > r["hybrid_astar"][1])
        more_share[algorithm] = more / len(both) if both else 1.0
        cusps = statistics.mean(r[algorithm][1] for r in ok) if ok else float("nan")
        took = sum(1 for r in ok if r[f"{algorithm} took hybrid_astar's plan"])
        p50s[algorithm], p95s[algorithm] = _percentile(times, 0.5), _percentile(times, 0.95)
        lines.append(
            f"| {label} | {algorithm} | {len(ok)}/{len(rows)} | {p50s[algorithm]:.2f} | {p95s[algorithm]:.2f} | "
            f"{max(times, default=float('nan')):.2f} | "
            f"{statistics.median(ratios) if ratios else float('nan'):.2f}x | {cusps:.2f} | {more}/{len(both)} | "
            f"{took if algorithm != 'hybrid_astar' else '-'} |"
        )
    rm50, ha50, ha95 = p50s["roadmap"], p50s["hybrid_astar"], p95s["hybrid_astar"]
    checks = [
        (f"{label}: roadmap p50 >= {SPEEDUP_P50:.0f}x faster than hybrid_astar", rm50 * SPEEDUP_P50 <= ha50,
         f"{rm50:.2f} vs {ha50:.2f} ms ({ha50 / max(rm50, 1e-6):.2f}x)"),
        (f"{label}: roadmap p95 <= hybrid_astar p95", p95s["roadmap"] <= ha95,
         f"{p95s['roadmap']:.2f} vs {ha95:.2f} ms"),
        (f"{label}: roadmap more cusps than hybrid_astar on <= 2 %", more_share["roadmap"] <= MORE_CUSPS_SHARE,
         f"{100 * more_share['roadmap']:.1f} %"),
        (f"{label}: waypoint p95 <= hybrid_astar p95", p95s["waypoint"] <= ha95,
         f"{p95s['waypoint']:.2f} vs {ha95:.2f} ms"),
    ]
    return lines, checks


def run_pose_station_bench(args: argparse.Namespace) -> int:
    """Run it on both shipped plants, print the table, write it to the report unless ``--no-write``."""
    from corridor.tools.benchmark_report import machine_description, progress_of, write_report

    quick = bool(getattr(args, "quick", False))
    count = getattr(args, "pose_requests", None) or (12 if quick else 60)
    bar = progress_of(args)
    load_before = os.getloadavg()[0]
    results = {label: measure_plant(path, count, 23 + i, bar) for i, (label, path) in enumerate(shipped_plants())}
    lines = [
        "## issue23-fleet: pose -> station through the service (`corridor bench service --requests pose-station`)",
        "",
        f"Machine: {machine_description()}. {'Quick run. ' if quick else ''}One warm `corridor serve` per plant "
        f"(prepared before ready), Zenoh TCP on loopback; {count} random free poses per plant (machine areas, "
        "lanes, junctions in turn; seed 23, 24) to random stations, `use_cache: false`, the algorithms "
        f"interleaved per request (their order turning). Load average (1 min) at the start / end: {load_before:.2f} / "
        f"{os.getloadavg()[0]:.2f}. Times are the replies' `total_ms`; speed-up = per-request median of "
        "hybrid_astar's time over the algorithm's; cusps = mean cusps per path; more cusps = requests whose path "
        "has more cusps than hybrid_astar's; took ha plan = replies whose plan is hybrid_astar's own "
        "(docs/planners.md, A free start or goal).",
        "",
        "| plant | algorithm | ok | p50 ms | p95 ms | max ms | speed-up | cusps | more cusps | took ha plan |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    checks = []
    for label, rows in results.items():
        table, met = summary_lines(label, rows)
        lines += table
        checks += met
    lines += ["", "| target | met | measured |", "|---|---|---|"]
    lines += [f"| {name} | {'yes' if ok else '**no**'} | {value} |" for name, ok, value in checks]
    markdown = "\n".join(lines) + "\n"
    print(markdown)
    path = write_report("issue23-fleet", markdown, args)
    if path is not None:
        print(f"written to {path}", file=sys.stderr)
    return 0
