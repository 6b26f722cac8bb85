"""``corridor bench traffic`` (issue 25): a simulated fleet on one plant, three modes in one run.

Simulated time (faster than real time), a fixed seed, ``--vehicles`` (e.g. 10,30,60) vehicles
for ``--minutes`` on ``--plant``; each drives random site-to-site missions (``traffic_sim``:
stations, plus parking poses when there are more vehicles than stations can keep moving), with
``--delays`` random pauses. Modes: ``none`` (plain plans at profile speeds, no reservations),
``mutex`` (one vehicle at a time in each corridor its footprint touches) and ``reserved`` (``corridor.core.traffic``'s
scheduler, in process). Per mode: missions per hour, mean and p95 delay against the unconstrained
plan time, conflicts (``spacetime_check``: overlapping footprints at the same time, every 0.05 s),
deadlocks (vehicles short of their goal 600 s after the run, no mission started meanwhile),
gridlocked vehicles (idle, wanting a mission, none granted for more than 600 s of the run), the reserved
plan's scheduling latency p50/p99. Paths are planned once per ordered site pair (roadmap, in
process) and reused.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from .spacetime_check import overlaps
from .traffic_routes import RouteBook, sites_for
from .traffic_sim import MODES, MutexSimulation, Outcome, Simulation

CHECK_STEP_S = 0.05


def percentile(values: list[float], q: float) -> float:
    """The ``q`` quantile (nearest rank), NaN of nothing."""
    if not values:
        return float("nan")
    return float(np.quantile(np.asarray(values, dtype=np.float64), q, method="nearest"))


def plant_file(name: str) -> Path:
    """``default``, ``warehouse`` or a plant file; raises InputError naming ``--plant``."""
    from corridor.core.errors import InputError
    from corridor.core.plant import default_plant_path

    folder = Path(default_plant_path()).parent
    if name == "default":
        return Path(default_plant_path())
    if name == "warehouse":
        return folder / "warehouse_plant.yaml"
    path = Path(name)
    if not path.is_file():
        raise InputError("plant", name, "must be default, warehouse or an existing plant file")
    return path


def simulation_class(mode: str) -> type[Simulation]:
    if mode == "mutex":
        return MutexSimulation
    if mode == "reserved":
        from .traffic_reserved import ReservedSimulation

        return ReservedSimulation
    return Simulation


def run_mode(book: RouteBook, mode: str, vehicles: int, seconds: float, seed: int, delays: bool,
             starts: list[int] | None = None) -> dict[str, Any]:
    """One mode's simulation and its outside check, as a row of numbers (``starts``: the vehicles'
    start sites, default a seeded shuffle)."""
    sim = simulation_class(mode)(book, vehicles, seconds, seed, delays, starts=starts)
    out: Outcome = sim.run()
    t0 = time.perf_counter()
    found = overlaps(out.tracks, book.profile.vehicle, CHECK_STEP_S)
    check_s = time.perf_counter() - t0
    pairs = {(o.a, o.b) for o in found}
    return {
        "mode": mode, "vehicles": vehicles, "missions": out.missions,
        "missions_per_hour": out.missions * 3600.0 / seconds,
        "delay_mean_s": float(np.mean(out.delays)) if out.delays else float("nan"),
        "delay_p95_s": percentile(out.delays, 0.95),
        "conflicts": len(found), "conflict_pairs": len(pairs), "deadlocks": out.deadlocks,
        "gridlocked": out.gridlocked, "longest_idle_s": out.longest_idle_s, "longest_gap_s": out.longest_gap_s,
        "blocked_requests": out.blocked, "retimed": out.retimed,
        "latency_p50_ms": percentile(out.latency_ms, 0.5) if mode == "reserved" else None,
        "latency_p99_ms": percentile(out.latency_ms, 0.99) if mode == "reserved" else None,
        "first_conflicts": [
            {"a": o.a, "b": o.b, "start": round(o.start, 2), "end": round(o.end, 2),
             "where": [list(map(lambda v: round(v, 2), p)) for p in o.where]} for o in found[:3]
        ],
        "sim_wall_s": out.wall_s, "check_wall_s": check_s,
    }


def run_traffic(plant_name: str, vehicle_counts: list[int], minutes: float, seed: int, delays: bool,
                modes: tuple[str, ...] = MODES, log: Any = None) -> dict[str, Any]:
    """Every mode for every vehicle count on one plant; the rows and the routes planned."""
    from corridor.core.plant import load_plant

    plant = load_plant(plant_file(plant_name))
    seconds = minutes * 60.0
    rows = []
    planned: list[float] = []
    for count in vehicle_counts:
        book = RouteBook(plant, sites_for(plant, count, seed))
        for mode in modes:
            if log:
                log(f"{plant.name}: {count} vehicles, {mode} ...")
            rows.append({"plant": plant.name, "sites": len(book.sites), **run_mode(book, mode, count, seconds, seed,
                                                                                   delays)})
            if log:
                r = rows[-1]
                log(f"  {r['missions']} missions ({r['missions_per_hour']:.0f}/h), "
                    f"delay mean {_num(r['delay_mean_s'])} "
                    f"p95 {_num(r['delay_p95_s'])} s, {r['conflicts']} conflicts, {r['deadlocks']} deadlocks, "
                    f"{r['gridlocked']} gridlocked (longest idle {r['longest_idle_s']:.0f} s), "
                    f"{r['blocked_requests']} blocked, latency p50 {_num(r['latency_p50_ms'], 2)} p99 "
                    f"{_num(r['latency_p99_ms'], 2)} ms (sim {r['sim_wall_s']:.1f} s, check {r['check_wall_s']:.1f} s)")
        planned += book.plan_ms
    return {"plant": plant.name, "minutes": minutes, "seed": seed, "delays": delays, "rows": rows,
            "route_plans": len(planned), "route_plan_p50_ms": percentile(planned, 0.5),
            "route_plan_p99_ms": percentile(planned, 0.99)}


def _ratio(row: dict[str, Any], base: dict[str, Any] | None) -> str:
    """``row``'s missions per hour over ``base``'s, "-" without a base row."""
    if not base or base["missions_per_hour"] <= 0:
        return "-"
    return f"{row['missions_per_hour'] / base['missions_per_hour']:.2f}"


def _num(value: Any, digits: int = 1) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "-"
    return f"{value:.{digits}f}"


def markdown(results: list[dict[str, Any]], command: str) -> str:
    """The report section: one table row per plant, vehicle count and mode, then the mutex ratio."""
    from .benchmark_report import machine_description

    delays = bool(results and results[0]["delays"])
    lines = [
        f"## Traffic (`corridor bench traffic`, issue 25){', random delays' if delays else ''}", "",
        f"`{command}`", "",
        f"Machine: {machine_description()}. Simulated time, seed {results[0]['seed'] if results else '-'}, "
        f"{results[0]['minutes'] if results else '-'} simulated minutes per row"
        f"{', random delays (half the missions pause 0-5 s once)' if delays else ''}. "
        "Sites: the stations, plus parking poses when there are more vehicles than stations can keep "
        "moving. Delay: arrival minus (ready + unconstrained plan time). Conflicts: runs of overlapping "
        "footprints found by the outside check (`corridor.tools.spacetime_check`, every 0.05 s). Latency: "
        "the in-process `schedule` call (paths are planned once per site pair and reused). Deadlocks: vehicles "
        "short of their goal 600 s after the run (no mission starts after it). Gridlocked: vehicles that "
        "wanted a mission and had none granted for more than 600 s of the run (standing idle, every site they "
        "tried refused); longest idle: the longest such wait (s). Mutex: one vehicle at a time in "
        "the corridors its footprint touches, from the last pose before it touches one to the first after it "
        "has left (both directions; nothing else coordinated, so it still has conflicts in machine areas). "
        "Every mode draws the same missions (per-vehicle seeded site orders, the first free site). Blocked "
        "requests: `Blocked` replies (the next free sites of the draw are tried, up to 3, then the vehicle "
        "tries again when the blocking window ends or the vehicle standing in the way departs, at the latest "
        "5 s later); re-timed: vehicles paused because a late one's moved windows met theirs.", "",
        "| plant | vehicles | sites | mode | missions/h | delay mean s | delay p95 s | conflicts | deadlocks | "
        "gridlocked | longest idle s | blocked requests | re-timed | latency p50 ms | latency p99 ms |",
        "|---|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    ratios = []
    plans: list[str] = []
    for res in results:
        by = {}
        for r in res["rows"]:
            by[(r["vehicles"], r["mode"])] = r
            lines.append(
                f"| {r['plant']} | {r['vehicles']} | {r['sites']} | {r['mode']} | {r['missions_per_hour']:.0f} | "
                f"{_num(r['delay_mean_s'])} | {_num(r['delay_p95_s'])} | {r['conflicts']} | {r['deadlocks']} | "
                f"{r.get('gridlocked', '-')} | {_num(r.get('longest_idle_s'), 0)} | {r['blocked_requests']} | "
                f"{_num(r.get('retimed'), 0)} | {_num(r['latency_p50_ms'], 2)} | "
                f"{_num(r['latency_p99_ms'], 2)} |"
            )
        for (count, mode), r in sorted(by.items()):
            if mode == "reserved":
                ratios.append(f"{res['plant']} at {count} vehicles: reserved / mutex missions per hour = "
                              f"{_ratio(r, by.get((count, 'mutex')))}, reserved / none = "
                              f"{_ratio(r, by.get((count, 'none')))}")
        plans.append(f"Route plans ({res['plant']}): {res['route_plans']}, p50 {_num(res['route_plan_p50_ms'], 2)} "
                     f"ms, p99 {_num(res['route_plan_p99_ms'], 2)} ms.")
    lines += [""] + plans  # after the table: a line inside it would end it
    if ratios:
        lines += [""] + [f"- {text}" for text in ratios]
    return "\n".join(lines) + "\n"


def run_traffic_bench(args: argparse.Namespace) -> int:
    """``corridor bench traffic``: run, print the markdown (or JSON), update the report."""
    from .benchmark_report import write_report

    def log(text: str) -> None:
        print(text, file=sys.stderr, flush=True)

    counts = [int(v) for v in str(args.vehicles).split(",")]
    plants = args.plant or ["warehouse", "default"]
    for name in plants:
        plant_file(name)  # every --plant refused up front, not after the first plant's run
    results = [run_traffic(name, counts, args.minutes, args.seed, args.delays, log=log)
               for name in plants]
    command = "corridor " + " ".join(sys.argv[1:])
    text = markdown(results, command)
    if args.json:
        print(json.dumps({"command": command, "results": results}, indent=1))
    else:
        print(text)
    path = write_report("issue25-traffic-delays" if args.delays else "issue25-traffic", text, args)
    if path is not None:
        log(f"written to {path}")
    return 0
