"""``corridor compare``: the paper's comparison of hybrid_astar, roadmap and waypoint over every
ordered station pair, for every vehicle profile of the plant (or one, ``--profile``): success,
p50/p95/max planning time, total and per-pair cusps, the share of pairs where an algorithm has
more cusps than hybrid_astar on the same pair, the median per-pair length ratio and time ratio
(speed-up) against hybrid_astar, cusps inside corridor lanes. Prints a table per profile and CSV,
shows a progress bar on stderr when it is a terminal and, with ``--output FILE`` (or ``$CORRIDOR_BENCH_REPORT``), writes
the tables into that report (section ``compare`` for the default plant, ``compare-<plant>`` for any
other)."""

from __future__ import annotations

import argparse
import csv
import io
import os
import sys
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from corridor.schemas.wire import ALGORITHMS as WIRE_ALGORITHMS

from .argtypes import positive_int, seconds
from .files import require_output_folder, require_report_file
from .flags import add_deprecated_alias

#: The baseline (plain Hybrid A*) first, then the paper's two planners.
ALGORITHMS = ("hybrid_astar", *(a for a in WIRE_ALGORITHMS if a != "hybrid_astar"))


@dataclass
class Row:
    start: str
    goal: str
    algorithm: str
    status: str
    time_ms: float
    vehicle: str = ""
    length: float = float("nan")
    cusps: int = 0
    corridor_cusps: int = 0
    heading_change: float = float("nan")
    legs: int = 0
    error: str = ""


def _corridor_cusps(path: Any) -> int:
    from corridor.core.path import count_cusps

    return sum(count_cusps(path.poses[p.start : p.end]) for p in path.parts if p.kind == "corridor")


def select_pairs(stations: list[str], limit: int | None) -> list[tuple[str, str]]:
    """Every ordered pair, or ``limit`` of them spread evenly over the list."""
    pairs = [(a, b) for a in stations for b in stations if a != b]
    if limit is not None and limit < len(pairs):
        idx = np.linspace(0, len(pairs) - 1, max(limit, 1)).round().astype(int)
        pairs = [pairs[i] for i in dict.fromkeys(idx.tolist())]
    return pairs


def run_pairs(
    plant: Any,
    pairs,
    algorithms,
    vehicle: str | None,
    timeout: float | None,
    progress: Any,
    leg_cache: Any = None,
    prepared_legs: bool = True,
) -> list[Row]:
    from corridor.core.path import path_metrics
    from corridor.core.planners import plan_route, route_request

    rows: list[Row] = []
    for a, b in pairs:
        for alg in algorithms:
            deadline = time.perf_counter() + timeout if timeout else None
            t0 = time.perf_counter()
            request = route_request(a, b, alg, vehicle=vehicle, deadline=deadline)
            result = plan_route(plant, request, leg_cache=leg_cache, prepared_legs=prepared_legs)
            dt = (time.perf_counter() - t0) * 1000.0
            row = Row(a, b, alg, result.status.value, dt, vehicle=result.vehicle, legs=len(result.legs))
            if result.ok:
                m = path_metrics(result.path.poses)
                row.length, row.cusps, row.heading_change = m.length, m.cusps, m.heading_change
                row.corridor_cusps = _corridor_cusps(result.path)
            else:
                row.error = result.error.message if result.error is not None else result.status.value
            rows.append(row)
            progress.set_postfix_str(f"{alg} {a}->{b}", refresh=False)
            progress.update(1)
    return rows


def _ratio_median(values: list[float]) -> float:
    finite = [v for v in values if np.isfinite(v)]
    return float(np.median(finite)) if finite else float("nan")


def summarize(rows: list[Row], algorithms) -> list[dict]:
    """Per algorithm (over the rows of one vehicle profile): the counts and statistics of the table;
    the per-pair comparisons are against hybrid_astar on the same (start, goal) when it solved it."""
    baseline = {(r.start, r.goal): r for r in rows if r.algorithm == "hybrid_astar" and r.status == "ok"}
    out = []
    for alg in algorithms:
        mine = [r for r in rows if r.algorithm == alg]
        ok = [r for r in mine if r.status == "ok"]
        times = np.array([r.time_ms for r in mine]) if mine else np.array([np.nan])
        paired = [(r, baseline[(r.start, r.goal)]) for r in ok if (r.start, r.goal) in baseline]
        more = sum(1 for r, h in paired if r.cusps > h.cusps)
        out.append(
            {
                "algorithm": alg,
                "queries": len(mine),
                "success": len(ok),
                "success_rate": len(ok) / len(mine) if mine else 0.0,
                "median_ms": float(np.median(times)),
                "p95_ms": float(np.percentile(times, 95)),
                "max_ms": float(np.max(times)),
                "median_length": float(np.median([r.length for r in ok])) if ok else float("nan"),
                "median_cusps": float(np.median([r.cusps for r in ok])) if ok else float("nan"),
                "total_cusps": int(sum(r.cusps for r in ok)),
                "cusps_per_pair": float(np.mean([r.cusps for r in ok])) if ok else float("nan"),
                "more_cusps_than_hybrid": more / len(paired) if paired else float("nan"),
                "length_ratio": _ratio_median([r.length / h.length if h.length > 0 else np.nan for r, h in paired]),
                "speedup": _ratio_median([h.time_ms / r.time_ms if r.time_ms > 0 else np.nan for r, h in paired]),
                "corridor_cusps": int(sum(r.corridor_cusps for r in ok)),
                "median_heading_change": float(np.median([r.heading_change for r in ok])) if ok else float("nan"),
            }
        )
    return out


def markdown_table(summary: list[dict]) -> str:
    lines = [
        "| algorithm | success | p50 ms | p95 ms | max ms | total cusps | cusps per pair | pairs with more cusps "
        "than hybrid_astar | length / hybrid_astar (median) | speed-up over hybrid_astar (median per pair) | "
        "cusps in corridors | median length m |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for s in summary:
        lines.append(
            f"| {s['algorithm']} | {s['success']}/{s['queries']} ({100 * s['success_rate']:.0f}%) | "
            f"{s['median_ms']:.1f} | {s['p95_ms']:.1f} | {s['max_ms']:.1f} | {s['total_cusps']} | "
            f"{s['cusps_per_pair']:.2f} | {100 * s['more_cusps_than_hybrid']:.1f}% | {s['length_ratio']:.2f} | "
            f"{s['speedup']:.1f}x | {s['corridor_cusps']} | {s['median_length']:.1f} |"
        )
    return "\n".join(lines)


def summary_csv(summary: list[dict]) -> str:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(summary[0]))
    w.writeheader()
    for s in summary:
        w.writerow({k: (round(v, 3) if isinstance(v, float) else v) for k, v in s.items()})
    return buf.getvalue()


def run_compare(args: argparse.Namespace) -> int:
    from corridor.service.commands.plan import load_plant_arg
    from corridor.service.progress import progress as progress_bar
    from corridor.tools.benchmark_report import machine_description, write_report

    if args.csv is not None:
        require_output_folder("csv", args.csv)
    require_report_file(args)
    load_start = os.getloadavg()[0]
    plant = load_plant_arg(args)
    if not plant.has_zones:
        from corridor.core.errors import InputError

        raise InputError("plant", args.plant, "compare needs a plant with zones and stations")
    algorithms = [a.strip() for a in args.algorithms.split(",") if a.strip()]
    stations = sorted(plant.stations, key=lambda s: (0, int(s)) if s.isdigit() else (1, s))
    limit = args.limit if args.limit is not None else (8 if args.quick else None)
    pairs = select_pairs(stations, limit)
    vehicles = [plant.profile(args.vehicle).name] if args.vehicle else list(plant.profiles)
    t0 = time.perf_counter()
    plant.prepare(vehicles)
    prepare_s = time.perf_counter() - t0
    prepared = not args.no_prepared_legs
    t0 = time.perf_counter()
    for vehicle in vehicles:
        if pairs:  # warm-up: JIT and the first searches, not counted
            run_pairs(plant, pairs[:1], algorithms, vehicle, args.timeout, progress_bar(enabled=False), None, prepared)
    warm_s = time.perf_counter() - t0
    legs_text = " No prepared legs (`--no-prepared-legs`): roadmap and waypoint search every leg."
    if prepared:
        from corridor.core.leg_preparation import prepare_legs

        for prof in plant.profiles.values():
            prof.legs.clear()  # the warm-up stored a few: prepare from nothing, to time it
        if not args.no_progress:
            print(f"preparing legs: {len(pairs)} roadmap plans x {len(vehicles)} profile(s) ...", file=sys.stderr)
        reports = prepare_legs(plant, vehicles, pairs=pairs)  # the compared pairs: all unless --limit
        legs_text = " Prepared legs: " + "; ".join(
            f"`{r.vehicle}` {r.legs} legs ({r.nbytes / 2**20:.1f} MiB) from {r.pairs} roadmap plans "
            f"in {r.seconds:.1f} s"
            for r in reports
        ) + (
            ", one thread, before timing. Roadmap and waypoint take every leg between fixed roadmap poses "
            "from them (hybrid_astar always searches)."
        )
        print("prepared legs:" + legs_text.split(":", 1)[1], file=sys.stderr)
    from corridor.service.plant_backend import freeze_long_lived

    freeze_long_lived()  # as the service does after preparing: no full GC pass inside a timed pair
    total = len(pairs) * len(algorithms) * len(vehicles)
    progress = progress_bar(total=total, desc="compare", unit="plan", enabled=not args.no_progress)
    rows: list[Row] = []
    sections = []
    csv_text = ""
    for vehicle in vehicles:
        leg_cache = _service_leg_cache() if args.leg_cache else None
        mine = run_pairs(plant, pairs, algorithms, vehicle, args.timeout, progress, leg_cache, prepared)
        rows += mine
        summary = summarize(mine, algorithms)
        prof = plant.profile(vehicle)
        vehicle_text = f"vehicle `{vehicle}` ({_vehicle_text(prof)})"
        sections.append((vehicle_text, markdown_table(summary), summary))
        for s_row in summary:
            s_row["vehicle"] = vehicle
        csv_text += summary_csv(summary)
    progress.close()
    prof = plant.profile(vehicles[0])
    limit_text = (
        f"{args.timeout:g} s per query"
        if args.timeout
        else f"{prof.params.max_planning_time:g} s per Hybrid A* leg (SearchParams.max_planning_time)"
    )
    header = (
        f"Plant `{plant.name}` (version {plant.version}), {len(stations)} stations, {len(pairs)} ordered pairs"
        f"{' (subset)' if len(pairs) < len(stations) * (len(stations) - 1) else ''}, vehicle profile(s) "
        f"{', '.join(vehicles)}; time limit {limit_text}. Planning time is "
        f"`plan_route` wall time after warm-up (heuristic fields of {len(plant.fixed_goals())} fixed goals "
        f"precomputed in {prepare_s:.1f} s for every profile, JIT warm-up {warm_s:.1f} s, then the long-lived "
        "objects frozen out of the garbage collector as in the service), one thread. "
        "Per-pair columns compare with hybrid_astar on the same pair: the share of pairs with more cusps, the "
        "median length ratio and the median of hybrid_astar time / this algorithm's time."
        + (
            " With the service's leg cache (`--leg-cache`): legs between fixed roadmap points are shared "
            "between pairs, as in `corridor serve`; every pair is planned once, so hybrid_astar's "
            "dock-to-dock legs never hit."
            if args.leg_cache
            else " No leg cache."
        )
        + legs_text
        + "\n\n"
        f"Machine: {machine_description()}; load average (1 min) {load_start:.1f} at the start, "
        f"{os.getloadavg()[0]:.1f} at the end (the machine is shared: ratios measured in one run are "
        "the numbers to compare)."
    )
    title = "corridor compare" + ("" if plant.name == "default" else f" --plant {plant.name}")
    title += " --leg-cache" if args.leg_cache else ""
    title += "" if prepared else " --no-prepared-legs"
    markdown = f"## {title}\n\n{header}\n"
    failures = [r for r in rows if r.status != "ok"]
    for vehicle_text, table, _summary in sections:
        markdown += f"\n### {vehicle_text}\n\n{table}\n"
        print(vehicle_text)
        print(table)
        print()
    if failures:
        markdown += (
            f"\n- failures: {len(failures)}: "
            + "; ".join(f"{r.vehicle} {r.algorithm} {r.start}->{r.goal} {r.status}" for r in failures[:10])
            + "\n"
        )
    for r in failures[:20]:
        print(f"failed: {r.vehicle} {r.algorithm} {r.start}->{r.goal}: {r.status}: {r.error}")
    print(csv_text, end="")
    if args.csv:
        _write_rows(args.csv, rows)
        print(f"per-query CSV: {args.csv}")
    name = "compare" if plant.name == "default" else f"compare-{plant.name}"
    name += "-leg-cache" if args.leg_cache else ""
    name += "" if prepared else "-searched-legs"
    path = write_report(name, markdown, args)
    if path is not None:
        print(f"wrote section {name!r} of {path}")
    return 0


def _service_leg_cache() -> Any:
    from corridor.service.cache import LegCache

    return LegCache(1_000_000, 4 << 30)


def _vehicle_text(prof: Any) -> str:
    fp = np.asarray(prof.vehicle.footprint)
    length, width = float(np.ptp(fp[:, 0])), float(np.ptp(fp[:, 1]))
    return f"{length:g} x {width:g} m, R {prof.vehicle.min_turning_radius:g} m"


def _write_rows(path: str, rows: list[Row]) -> None:
    columns = [
        "start",
        "goal",
        "algorithm",
        "status",
        "vehicle",
        "time_ms",
        "length",
        "cusps",
        "corridor_cusps",
        "heading_change",
        "legs",
        "error",
    ]
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(columns)
        for r in rows:
            w.writerow(
                [
                    r.start,
                    r.goal,
                    r.algorithm,
                    r.status,
                    r.vehicle,
                    f"{r.time_ms:.3f}",
                    f"{r.length:.3f}",
                    r.cusps,
                    r.corridor_cusps,
                    f"{r.heading_change:.3f}",
                    r.legs,
                    r.error,
                ]
            )


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``compare``."""
    from corridor.service.commands.plan import add_plant_arguments

    from .parsers import add_command

    p = add_command(
        sub, "compare", "compare hybrid_astar, roadmap and waypoint over all station pairs",
        "Plan every ordered station pair of a plant with each algorithm and print a markdown summary (time,\n"
        "length, cusps, clearance, failures); --output FILE updates that section of a report, --csv FILE\n"
        "writes every query.",
        ["corridor compare --quick", "corridor compare --plant maps/warehouse_plant.yaml --limit 20 --csv runs.csv"],
    )
    add_plant_arguments(p)
    profile = p.add_argument(
        "--profile", dest="vehicle", default=None, metavar="NAME",
        help="one vehicle profile (default: every profile of the plant)",
    )
    add_deprecated_alias(p, "--vehicle", profile)
    p.add_argument(
        "--algorithms", default=",".join(ALGORITHMS), metavar="LIST", help="comma-separated (default: all three)"
    )
    p.add_argument("--limit", type=positive_int, default=None, help="only N ordered pairs, spread over all of them")
    p.add_argument("--quick", action="store_true", help="8 pairs (a smoke test)")
    p.add_argument("--timeout", type=seconds, default=None, help="time limit per query in seconds")
    p.add_argument("--leg-cache", action="store_true", help="share legs between pairs with the service's leg cache")
    p.add_argument(
        "--no-prepared-legs",
        action="store_true",
        help="do not prepare the legs between fixed roadmap poses: roadmap and waypoint search every leg",
    )
    p.add_argument("--csv", default=None, metavar="FILE", help="write every query as CSV")
    from corridor.tools.benchmark_report import add_output_arguments

    add_output_arguments(p)
    from corridor.service.progress import add_progress_argument

    add_progress_argument(p)
    p.set_defaults(func=run_compare)
