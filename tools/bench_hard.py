"""``corridor bench core --hard``: the hard goals of ``maps/hard_goals.json`` (poses pressed
against walls, station fronts, headings against the lane; each proven reachable) on both
shipped plants, planned by every algorithm through ``plan_route`` on a prepared plant: solved
count, p50 / p95 / max wall time per plan (ms), its thread CPU time (less load-sensitive), the
expansions of the legs the plan kept (load-independent; alternatives tried and dropped not counted),
each row's three slowest plans (their searched legs, their kernel runs in order from
``search.runs.traced_runs`` and the notes on a stalled leg or an alternative taken), and the
failures' reasons.
``--stall-expansions 0`` measures the search without its stall fallback (as before it existed)."""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from dataclasses import replace
from typing import Any

import numpy as np

from corridor.core.path import validate_path
from corridor.core.planners import ALGORITHMS, plan_route, route_request
from corridor.core.plant import Plant, load_plant, shipped_plant_path
from corridor.core.search.runs import KernelRun, traced_runs

from .benchmark_report import machine_description, write_report
from .hard_goals import load_hard_goals

QUERY_SECONDS = 10.0  # each query's deadline
SLOWEST = 3  # plans per row described with their kernel runs


def _target(plant: Plant, value: Any) -> Any:
    return value if isinstance(value, str) else tuple(float(v) for v in value)


def with_stall_expansions(plant: Plant, stall: int | None) -> None:
    """Set every profile planner's ``stall_expansions`` (None: keep the plant's)."""
    if stall is None:
        return
    for prof in plant.profiles.values():
        prof.planner.params = replace(prof.planner.params, stall_expansions=int(stall))


def run_hard_plant(name: str, queries: list[dict[str, Any]], stall: int | None = None,
                   algorithms: tuple[str, ...] = tuple(ALGORITHMS)) -> list[dict[str, Any]]:
    """One row per algorithm: the plant ``name``'s hard queries planned once each, each algorithm on
    a plant of its own (loaded and prepared afresh: no algorithm finds the heuristic fields towards
    the free goals that another's searches expanded, so each pays its cold fields as a request does)."""
    rows = []
    for algorithm in algorithms:
        plant = load_plant(shipped_plant_path(name))
        plant.prepare()
        with_stall_expansions(plant, stall)
        ids = sorted(plant.stations)
        plan_route(plant, route_request(ids[0], ids[1], algorithm))  # warm-up: kernels loaded, workspaces
        times, cpu, expansions, failures, invalid, described = [], [], [], [], 0, []
        for query in queries:
            t0, c0 = time.perf_counter(), time.thread_time()
            request = route_request(_target(plant, query["start"]), _target(plant, query["goal"]), algorithm,
                                    deadline=t0 + QUERY_SECONDS)
            with traced_runs() as kernel_runs:
                result = plan_route(plant, request)
            times.append((time.perf_counter() - t0) * 1000.0)
            cpu.append((time.thread_time() - c0) * 1000.0)
            expansions.append(sum(leg.expansions for leg in result.legs))
            described.append((cpu[-1], slowest_text(query, cpu[-1], result, kernel_runs)))
            if result.ok:
                if validate_path(result.path, result.checker, 0.08) or len(result.checker.path_collisions(
                        result.path.poses)):
                    invalid += 1
            else:
                reason = getattr(result.error, "reason", None) or result.status.value
                failures.append(f"{query['kind']} {query['goal']}: {reason}")
        rows.append({"plant": name, "algorithm": algorithm, "queries": len(queries),
                     "solved": len(queries) - len(failures), "invalid": invalid,
                     "p50": float(np.median(times)) if times else math.nan,
                     "p95": float(np.percentile(times, 95)) if times else math.nan,
                     "max": max(times, default=math.nan), "failures": failures,
                     "slowest": [text for _ms, text in sorted(described, key=lambda d: -d[0])[:SLOWEST]],
                     "cpu_p50": float(np.median(cpu)) if cpu else math.nan,
                     "cpu_p95": float(np.percentile(cpu, 95)) if cpu else math.nan,
                     "exp_p50": float(np.median(expansions)) if expansions else math.nan,
                     "exp_p95": float(np.percentile(expansions, 95)) if expansions else math.nan})
    return rows


def slowest_text(query: dict[str, Any], cpu_ms: float, result: Any, kernel_runs: list[KernelRun] = ()) -> str:
    """One line on a plan: its query, CPU time, the legs it kept (label: expansions, ms), its
    kernel runs in order (``timeline``) and the notes that say why it took the plan it took (a
    leg that stalled, an alternative taken)."""
    legs = ", ".join(f"{leg.label} {leg.expansions:,} exp {leg.time_ms:.0f} ms" for leg in result.legs
                     if not leg.cached and not leg.prepared)
    notes = "; ".join(n for n in result.notes if "stalled" in n or "fewest manoeuvres" in n)
    runs = f"; kernel runs: {timeline(kernel_runs)}" if kernel_runs else ""
    return (f"{query['kind']} {query['start']} -> {query['goal']}: {cpu_ms:.1f} ms CPU; searched legs kept: "
            f"{legs or 'none'}{runs}" + (f"; {notes}" if notes else ""))


def timeline(kernel_runs: list[KernelRun]) -> str:
    """The kernel runs of one plan in order: F (forward) or R (reversed), expansions, outcome
    (``ok`` or why it stopped) and thread CPU ms, then the share of the plan's CPU they took."""
    return ", ".join(f"{'R' if r.reversed else 'F'} {r.expansions:,} {r.outcome} {r.cpu_ms:.1f} ms"
                     for r in kernel_runs) + f" (kernel {sum(r.cpu_ms for r in kernel_runs):.1f} ms)"


def render_hard(rows: list[dict[str, Any]], stall: int | None) -> str:
    """The markdown table of ``run_hard_plant`` rows."""
    setting = "the plants' stall_expansions" if stall is None else f"stall_expansions {stall}"
    lines = [
        f"Hard goals (maps/hard_goals.json), {setting}; wall and thread CPU time of `plan_route` per query on a "
        "prepared plant (expansions: of the legs the plan kept), "
        f"{machine_description()}, load average {os.getloadavg()[0]:.2f}.",
        "",
        "| plant | algorithm | solved | invalid | p50 ms | p95 ms | max ms | CPU p50 / p95 ms | expansions p50 / p95 |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(f"| {r['plant']} | {r['algorithm']} | {r['solved']}/{r['queries']} | {r['invalid']} | "
                     f"{r['p50']:.1f} | {r['p95']:.1f} | {r['max']:.1f} | {r['cpu_p50']:.1f} / {r['cpu_p95']:.1f} | "
                     f"{r['exp_p50']:,.0f} / {r['exp_p95']:,.0f} |")
    lines += ["", f"Slowest {SLOWEST} plans per row (thread CPU; kernel runs F forward / R reversed):",
              *(f"- {r['plant']} {r['algorithm']}: {text}" for r in rows for text in r["slowest"])]
    failed = [f"- {r['plant']} {r['algorithm']}: {f}" for r in rows for f in r["failures"]]
    if failed:
        lines += ["", "Failures:", *failed]
    return "\n".join(lines)


def run_hard_bench(args: argparse.Namespace) -> int:
    """``corridor bench core --hard``: print (and record unless ``--no-write``) the table."""
    stall = getattr(args, "stall_expansions", None)
    goals = load_hard_goals()
    rows = []
    for name, queries in goals.items():
        if args.quick:
            queries = queries[:6]
        print(f"bench core --hard: {name}: {len(queries)} queries", file=sys.stderr, flush=True)
        rows += run_hard_plant(name, queries, stall)
    markdown = render_hard(rows, stall)
    print(markdown)
    path = write_report("core-hard", markdown, args)
    if path is not None:
        print(f"written to {path}", file=sys.stderr)
    return 0 if all(r["invalid"] == 0 for r in rows) else 1
